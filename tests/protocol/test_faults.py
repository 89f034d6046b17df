"""Fault decisions are a pure function of the message and the receiver; reordering and per-kind faults."""

from __future__ import annotations

import random

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from coop_actors.behaviours import Persona
from coop_actors.loop import CreatureLoop
from protocol.errors import ScenarioError
from protocol.faults import (
    REORDER_HOLD,
    RF_KINDS,
    Decision,
    FaultPlan,
    LinkFaults,
    LinkPhase,
    Partition,
    cut_by_partition,
    decide,
    healed,
    unit_draws,
    with_link_phase,
    with_partition,
)
from protocol.messages import Chirp, MsgId, Observation, Tick
from protocol.scenario import Budget, load_scenario, parse_scenario
from world_service.checkers import RfLedger


def test_the_same_message_and_receiver_always_get_the_same_decision() -> None:
    plan = FaultPlan(loss=0.3, latency=(1, 5), dup=0.2)
    a = [decide(plan, 7, "chirp", "w1", 1, seq, "w2", 10) for seq in range(200)]
    b = [decide(plan, 7, "chirp", "w1", 1, seq, "w2", 10) for seq in range(200)]
    assert a == b


def test_another_seed_gives_another_schedule() -> None:
    plan = FaultPlan(loss=0.3, latency=(1, 5))
    a = [decide(plan, 1, "chirp", "w1", 1, seq, "w2", 10) for seq in range(100)]
    b = [decide(plan, 2, "chirp", "w1", 1, seq, "w2", 10) for seq in range(100)]
    assert a != b


def test_loss_probability_is_honoured_over_many_messages() -> None:
    plan = FaultPlan(loss=0.25)
    dropped = sum(decide(plan, 3, "chirp", "w1", 1, seq, "w2", 0).dropped for seq in range(20_000))
    assert 0.23 < dropped / 20_000 < 0.27


def test_latency_stays_within_its_range_and_covers_it() -> None:
    plan = FaultPlan(latency=(2, 4))
    dues = {decide(plan, 3, "chirp", "w1", 1, seq, "w2", 100).due[0] - 100 for seq in range(2000)}
    assert dues == {2, 3, 4}


def test_a_duplicated_message_is_due_twice() -> None:
    plan = FaultPlan(dup=1.0, latency=(1, 3))
    d = decide(plan, 3, "chirp", "w1", 1, 0, "w2", 5)
    assert d.cause == "duplicate" and len(d.due) == 2 and all(6 <= t <= 8 for t in d.due)


def test_a_kind_can_have_its_own_faults() -> None:
    plan = FaultPlan(loss=0.0, kinds={"help_req": LinkFaults(loss=1.0)})
    assert decide(plan, 1, "help_req", "r3", 1, 0, "r2", 1).dropped
    assert not decide(plan, 1, "chirp", "r3", 1, 0, "r2", 1).dropped


def test_a_partition_cuts_both_ways_only_while_it_lasts() -> None:
    parts = [Partition(start=10, end=20, groups=[["b1", "b2"], ["r1", "r2"]])]
    assert cut_by_partition(parts, "b1", "r1", 10)
    assert cut_by_partition(parts, "r2", "b2", 19)
    assert not cut_by_partition(parts, "b1", "b2", 15)
    assert not cut_by_partition(parts, "b1", "r1", 20)
    assert not cut_by_partition(parts, "b1", "r3", 15)


def test_a_one_way_partition_silences_only_its_first_group() -> None:
    parts = [Partition(start=0, end=100, groups=[["b1"], ["r1"]], oneway=True)]
    assert cut_by_partition(parts, "b1", "r1", 5)
    assert not cut_by_partition(parts, "r1", "b1", 5)


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    seq=st.integers(0, 10**6),
    loss=st.floats(0, 1),
    tick=st.integers(0, 10**5),
    lo=st.integers(1, 5),
    extra=st.integers(0, 5),
    dup=st.floats(0, 1),
)
def test_every_decision_delivers_after_the_send_tick_or_drops(
    seed: int, seq: int, loss: float, tick: int, lo: int, extra: int, dup: float
) -> None:
    plan = FaultPlan(loss=loss, latency=(lo, lo + extra), dup=dup)
    d = decide(plan, seed, "chirp", "a", 1, seq, "b", tick)
    assert d.dropped == (d.cause == "loss")
    assert all(tick + lo <= t <= tick + lo + extra for t in d.due)
    assert len(d.due) in (0, 1, 2)


# ---------------------------------------------------------------- reordering and per-kind faults


def decide_before_reorder(
    plan: FaultPlan, seed: int, kind: str, sender: str, inc: int, seq: int, receiver: str, sent_tick: int
) -> Decision:
    """decide() as it was before reordering existed, when a kind's override replaced the plan's faults."""
    if cut_by_partition(plan.partitions, sender, receiver, sent_tick):
        return Decision(due=(), cause="partition")
    link = plan.kinds.get(kind) or LinkFaults(loss=plan.loss, latency=plan.latency, dup=plan.dup)
    u_loss, u_lat, u_dup, u_lat2 = unit_draws(seed, sender, inc, seq, receiver)
    if u_loss < link.loss:
        return Decision(due=(), cause="loss")
    lo, hi = link.latency
    first = sent_tick + lo + min(hi - lo, int(u_lat * (hi - lo + 1)))
    if u_dup < link.dup:
        return Decision(due=(first, sent_tick + lo + min(hi - lo, int(u_lat2 * (hi - lo + 1)))), cause="duplicate")
    return Decision(due=(first,), cause="deliver")


NAMES = st.sampled_from(["w1", "w2", "r3", "b1", "help-bot_7"])
PROBABILITY = st.one_of(st.just(0.0), st.just(1.0), st.floats(0, 1))


@st.composite
def latencies(draw: st.DrawFn) -> tuple[int, int]:
    lo = draw(st.integers(1, 20))
    return lo, lo + draw(st.integers(0, 20))


@st.composite
def messages(draw: st.DrawFn) -> tuple[int, str, str, int, int, str, int]:
    """(seed, kind, sender, inc, seq, receiver, sent tick)."""
    return (
        draw(st.integers(-(2**40), 2**40)),
        draw(st.sampled_from(RF_KINDS)),
        draw(NAMES),
        draw(st.integers(0, 50)),
        draw(st.integers(0, 2**32 - 1)),
        draw(NAMES),
        draw(st.integers(0, 10**6)),
    )


@settings(max_examples=400, deadline=None)
@given(
    msg=messages(),
    loss=PROBABILITY,
    dup=PROBABILITY,
    latency=latencies(),
    cut=st.booleans(),
    other=st.sampled_from(RF_KINDS),
)
def test_without_reordering_every_decision_is_the_one_made_before_reordering_existed(
    msg: tuple[int, str, str, int, int, str, int],
    loss: float,
    dup: float,
    latency: tuple[int, int],
    cut: bool,
    other: str,
) -> None:
    kind, tick = msg[1], msg[6]
    partitions = [Partition(start=tick - 5 if tick >= 5 else 0, end=tick + 5, groups=[["w1", "b1"], ["w2", "r3"]])]
    # An override on another kind, which neither the old nor the new rule lets touch this one.
    kinds = {other: LinkFaults(loss=0.5, latency=(3, 9), dup=0.5)} if other != kind else {}
    plan = FaultPlan(loss=loss, latency=latency, dup=dup, kinds=kinds, partitions=partitions if cut else [])
    assert decide(plan, *msg) == decide_before_reorder(plan, *msg)


@settings(max_examples=300, deadline=None)
@given(msg=messages(), loss=PROBABILITY, dup=PROBABILITY, latency=latencies())
def test_a_kind_override_over_a_plan_without_link_faults_decides_as_it_did_when_it_replaced_them(
    msg: tuple[int, str, str, int, int, str, int], loss: float, dup: float, latency: tuple[int, int]
) -> None:
    plan = FaultPlan(kinds={msg[1]: LinkFaults(loss=loss, latency=latency, dup=dup)})
    assert decide(plan, *msg) == decide_before_reorder(plan, *msg)


def test_without_reordering_twenty_thousand_seeded_random_decisions_are_the_ones_made_before() -> None:
    rng = random.Random(611)
    plans = []
    for i in range(50):
        lo = rng.randrange(1, 6)
        loss, dup = (rng.random() if i % 3 else 0.0), (rng.random() if i % 2 else 0.0)
        plans.append(FaultPlan(loss=loss, latency=(lo, lo + rng.randrange(6)), dup=dup))
    for i in range(20_000):
        msg = (rng.randrange(-(2**31), 2**31), rng.choice(RF_KINDS), rng.choice(["w1", "r2", "b1"]), rng.randrange(4))
        rest = (rng.randrange(2**20), rng.choice(["w2", "r3"]), rng.randrange(10**5))
        plan = plans[i % len(plans)]
        assert decide(plan, *msg, *rest) == decide_before_reorder(plan, *msg, *rest), (plan, msg, rest)


def test_a_reordered_message_is_held_back_one_to_reorder_hold_ticks_beyond_its_latency() -> None:
    plan = FaultPlan(latency=(2, 2), reorder=1.0)
    holds = set()
    for seq in range(400):
        d = decide(plan, 3, "chirp", "w1", 1, seq, "w2", 100)
        assert d.cause == "reorder" and len(d.due) == 1
        holds.add(d.due[0] - 102)
    assert holds == set(range(1, REORDER_HOLD + 1))


def test_a_message_held_back_is_overtaken_by_a_later_one_its_sender_sent_in_the_same_tick() -> None:
    plan = FaultPlan(kinds={"help_req": LinkFaults(reorder=1.0)})
    held = decide(plan, 1, "help_req", "r3", 1, 4, "r2", 10)
    later = decide(plan, 1, "help_claim", "r3", 1, 5, "r2", 10)
    assert held.cause == "reorder" and later.cause == "deliver"
    assert later.due[0] == 11 < held.due[0]


def test_reordering_is_drawn_with_its_probability_and_holds_every_copy_of_a_duplicate() -> None:
    plan = FaultPlan(reorder=0.3)
    causes = [decide(plan, 5, "chirp", "w1", 1, seq, "w2", 0).cause for seq in range(20_000)]
    assert 0.28 < causes.count("reorder") / 20_000 < 0.32
    assert set(causes) == {"deliver", "reorder"}
    both = decide(FaultPlan(dup=1.0, reorder=1.0, latency=(1, 3)), 5, "chirp", "w1", 1, 0, "w2", 0)
    assert both.cause == "duplicate+reorder" and len(both.due) == 2 and all(t >= 2 for t in both.due)


def test_a_dropped_message_is_never_reordered() -> None:
    plan = FaultPlan(loss=1.0, reorder=1.0)
    assert decide(plan, 5, "chirp", "w1", 1, 0, "w2", 0) == Decision(due=(), cause="loss")


def test_a_kind_override_adds_to_the_plans_faults() -> None:
    plan = FaultPlan(
        loss=0.5, latency=(2, 4), dup=0.2, reorder=0.1, kinds={"help_req": LinkFaults(loss=0.5, latency=(3, 3))}
    )
    assert plan.link("help_req") == LinkFaults(loss=0.75, latency=(3, 4), dup=0.2, reorder=0.1)
    assert plan.link("chirp") == LinkFaults(loss=0.5, latency=(2, 4), dup=0.2, reorder=0.1)
    both = FaultPlan(dup=0.5, reorder=0.5, kinds={"chirp": LinkFaults(dup=0.5, reorder=0.2, latency=(1, 9))})
    assert both.link("chirp") == LinkFaults(loss=0.0, latency=(1, 9), dup=0.75, reorder=0.6)


def test_an_all_default_override_leaves_the_plans_faults_exactly_as_they_are() -> None:
    plan = FaultPlan(loss=0.2, latency=(1, 3), dup=0.1, reorder=0.7, kinds={"chirp": LinkFaults()})
    assert plan.link("chirp") == plan.link("help_req") == LinkFaults(0.2, (1, 3), 0.1, 0.7)


def test_a_scenario_naming_an_unknown_message_kind_is_refused_naming_the_kind() -> None:
    data = {
        "name": "x",
        "radius": 100,
        "creatures": [{"name": "w1", "kind": "wanderer", "x": 0, "y": 0}],
        "faults": {"kinds": {"help_requst": {"loss": 0.5}}},
    }
    with pytest.raises(ScenarioError) as err:
        parse_scenario(data)
    assert str(err.value) == (
        "faults.kinds: 'help_requst' is not an RF message kind (chirp, locate_req, locate_reply, help_req, "
        "help_claim, help_confirm, help_progress, help_done, help_cancel, task_note, map_report)"
    )
    text = "[faults.kinds.help_req]\nloss = 0.5\nlatency = [4, 2]\n"
    toml = 'name = "x"\nradius = 100\n[[creatures]]\nname = "w1"\nkind = "wanderer"\nx = 0\ny = 0\n' + text
    with pytest.raises(ScenarioError) as err:
        load_scenario(toml, "bad.toml")
    assert str(err.value) == "bad.toml: faults.kinds.help_req.latency: 4..2 is an empty range"


def test_the_receiver_loop_and_the_worlds_rf_ledger_agree_on_every_reordered_message() -> None:
    plan = FaultPlan(loss=0.1, latency=(1, 2), dup=0.1, reorder=0.3, kinds={"chirp": LinkFaults(reorder=0.2)})
    me = Persona(run="r-1", name="w1", kind="wanderer", inc=1, seed=5, radius=10.0)
    loop = CreatureLoop(me, Budget(), plan, seed=5)
    ledger = RfLedger(plan, seed=5)
    first_heard: dict[MsgId, int] = {}
    causes: set[str] = set()
    seqs = {"w2": 0, "w3": 0}
    for t in range(1, 40):
        # Tick t: the receiver acts on what is due, then the others send (stamped t) and it hears them.
        tick = Tick(run="r-1", sender="world", inc=0, seq=t, tick=t, sent=[], roster=["w1", "w2", "w3"])
        obs = Observation(run="r-1", sender="world", inc=0, seq=t, tick=t, x=0, y=0, heading=0, speed=0)
        out = loop.step(tick, obs)
        ledger.on_act("w1", 1, t, out.act.delivered)
        causes |= {item.cause for item in out.faults.items} if out.faults else set()
        for m in out.act.delivered:
            first_heard.setdefault(m, t)
        for sender in seqs if t < 30 else ():
            for _ in range(2):  # two a tick, so the second can overtake the first
                seq = seqs[sender]
                seqs[sender] += 1
                ledger.on_sent(sender, 1, seq, "chirp", t)
                loop.receive(Chirp(run="r-1", sender=sender, inc=1, seq=seq, tick=t, x=0, y=0))
    checked, violations = ledger.audit(39)
    assert checked == sum(seqs.values()) and violations == []
    assert {"reorder", "deliver"} <= causes
    overtaken = [
        m
        for m, at in first_heard.items()
        if any(n.sender == m.sender and n.seq > m.seq and first_heard[n] < at for n in first_heard)
    ]
    assert overtaken, "a later message from the same sender arrived first"


# ---------------------------------------------------------------- faults changed live


def test_a_phase_replaces_the_plans_link_faults_from_its_start_and_kind_overrides_still_add() -> None:
    plan = FaultPlan(loss=0.1, kinds={"help_req": LinkFaults(loss=0.5)})
    plan = with_link_phase(plan, LinkPhase(start=20, loss=0.0, latency=(2, 4)))
    assert plan.link("chirp", 19) == LinkFaults(loss=0.1)
    assert plan.link("chirp", 20) == LinkFaults(loss=0.0, latency=(2, 4))
    assert plan.link("help_req", 25).loss == 0.5
    # A second change at the same tick replaces the first; one at a later tick follows it.
    plan = with_link_phase(with_link_phase(plan, LinkPhase(start=20, loss=1.0)), LinkPhase(start=30))
    assert [p.start for p in plan.phases] == [20, 30] and plan.link("chirp", 29).loss == 1.0
    assert plan.last_fault_tick == 30 and not plan.is_empty


def test_a_heal_ends_the_partitions_in_force_and_keeps_the_ones_still_to_come() -> None:
    plan = FaultPlan(partitions=[Partition(0, 100, [["a"], ["b"]]), Partition(200, 300, [["a"], ["c"]])])
    assert [(p.start, p.end) for p in healed(plan, 50).partitions] == [(0, 50), (200, 300)]


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    seq=st.integers(0, 10**6),
    change=st.integers(1, 1000),
    before=st.integers(1, 1000),
    loss=PROBABILITY,
    dup=PROBABILITY,
    reorder=PROBABILITY,
    lo=st.integers(1, 5),
    extra=st.integers(0, 5),
    base_loss=PROBABILITY,
)
def test_a_live_change_never_alters_the_decision_about_a_message_sent_before_it(
    seed: int,
    seq: int,
    change: int,
    before: int,
    loss: float,
    dup: float,
    reorder: float,
    lo: int,
    extra: int,
    base_loss: float,
) -> None:
    plan = FaultPlan(loss=base_loss, partitions=[Partition(0, 10**6, [["a"], ["c"]])])
    sent = max(0, change - before)
    changed = [
        with_link_phase(plan, LinkPhase(change, loss, (lo, lo + extra), dup, reorder)),
        with_partition(plan, Partition(change, change + 50, [["a"], ["b"]])),
        healed(plan, change),
    ]
    for receiver in ("b", "c"):
        was = decide(plan, seed, "chirp", "a", 1, seq, receiver, sent)
        assert all(decide(p, seed, "chirp", "a", 1, seq, receiver, sent) == was for p in changed)
    # From the change on, the new faults decide: a lossless phase drops nothing, a healed partition cuts nothing.
    lossless = with_link_phase(plan, LinkPhase(change))
    assert not decide(lossless, seed, "chirp", "a", 1, seq, "b", change).dropped
    assert decide(healed(plan, change), seed, "chirp", "a", 1, seq, "c", change).cause != "partition"
