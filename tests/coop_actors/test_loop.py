"""The budgeted control loop: reception, the injector, delivery order and the four budgets."""

from __future__ import annotations

import msgspec
import pytest

import coop_actors.loop as loop_module
from coop_actors.behaviours import Persona
from coop_actors.behaviours.tunables import KEEP_SEEN, RF_BYTES_PER_OP
from coop_actors.campaign.inproc import run_inproc
from coop_actors.loop import CreatureLoop
from coop_actors.scenarios import resolve_scenario
from protocol.faults import FaultPlan, decide
from protocol.messages import Chirp, HelpRequest, Link, MsgId, Observation, SentCount, Tick
from protocol.radio import Radio
from protocol.scenario import Budget

RUN = "loop-1"
OVERRUNS = ("ops_overruns", "plan_degraded", "inbox_deferred", "state_overruns", "state_trims", "rf_deferred")


def persona(name: str = "w1", kind: str = "wanderer") -> Persona:
    return Persona(run=RUN, name=name, kind=kind, inc=1, seed=3, radius=10.0)


def tick(t: int, sent: list[SentCount] | None = None, roster: list[str] | None = None) -> Tick:
    return Tick(run=RUN, sender="world", inc=0, seq=t, tick=t, sent=sent or [], roster=roster or ["w1", "w2", "w3"])


def obs(t: int) -> Observation:
    return Observation(run=RUN, sender="world", inc=0, seq=t, tick=t, x=0, y=0, heading=0, speed=0)


def chirp(sender: str, seq: int, t: int) -> Chirp:
    return Chirp(run=RUN, sender=sender, inc=1, seq=seq, tick=t, x=seq, y=0)


def test_a_tick_waits_for_every_message_its_manifest_names() -> None:
    loop = CreatureLoop(persona(), Budget(), FaultPlan(), seed=3)
    loop.step(tick(1), obs(1))  # listening from the run's first tick
    manifest = tick(2, sent=[SentCount("w2", 1, 3)])
    loop.receive(chirp("w2", 0, 1))
    loop.receive(chirp("w2", 2, 1))
    assert loop.missing(manifest) == 1
    loop.receive(chirp("w2", 1, 1))
    assert loop.missing(manifest) == 0


def test_messages_due_at_a_tick_are_delivered_in_sender_then_seq_order_whatever_the_arrival_order() -> None:
    loop = CreatureLoop(persona(), Budget(), FaultPlan(), seed=3)
    for msg in (chirp("w3", 1, 1), chirp("w2", 0, 1), chirp("w3", 0, 1), chirp("w2", 1, 1)):
        loop.receive(msg)
    out = loop.step(tick(2), obs(2))
    assert out.act.delivered == [MsgId("w2", 1, 0), MsgId("w2", 1, 1), MsgId("w3", 1, 0), MsgId("w3", 1, 1)]


def test_a_message_the_bus_repeats_is_delivered_once_but_an_injected_duplicate_twice() -> None:
    loop = CreatureLoop(persona(), Budget(), FaultPlan(), seed=3)
    loop.receive(chirp("w2", 0, 1))
    loop.receive(chirp("w2", 0, 1))
    assert loop.step(tick(2), obs(2)).act.delivered == [MsgId("w2", 1, 0)]
    dup = CreatureLoop(persona(), Budget(), FaultPlan(dup=1.0), seed=3)
    dup.receive(chirp("w2", 0, 1))
    assert dup.step(tick(2), obs(2)).act.delivered == [MsgId("w2", 1, 0)] * 2
    assert dup.counters().rf_duplicated == 1


def test_the_injector_decides_each_message_as_its_pure_function_says_and_traces_it() -> None:
    plan = FaultPlan(loss=0.5, latency=(1, 3))
    loop = CreatureLoop(persona(), Budget(), plan, seed=9)
    for seq in range(40):
        loop.receive(chirp("w2", seq, 1))
    delivered: list[MsgId] = []
    decisions = []
    for t in (2, 3, 4):
        out = loop.step(tick(t), obs(t))
        delivered += out.act.delivered
        if out.faults:
            decisions += out.faults.items
    expected = [seq for seq in range(40) if not decide(plan, 9, "chirp", "w2", 1, seq, "w1", 1).dropped]
    assert sorted(m.seq for m in delivered) == expected
    assert [d.msg.seq for d in decisions] == list(range(40))
    assert loop.counters().rf_dropped == 40 - len(expected)


def test_rf_beyond_the_byte_budget_is_deferred_to_the_next_tick_in_order_and_counted() -> None:
    p = Persona(run=RUN, name="r3", kind="retriever", inc=1, seed=3, radius=16.0)
    loop = CreatureLoop(p, Budget(rf_bytes=120), FaultPlan(), seed=3)
    msgs = [HelpRequest(run=RUN, sender="r3", inc=1, seq=i, tick=1, episode=i, x=1, y=2) for i in range(3)]
    first, _, _ = loop._send(1, msgs)
    assert 0 < len(first) < 3
    assert loop.counters().rf_deferred == 3 - len(first)
    later = loop._send(2, [])[0] + loop._send(3, [])[0]
    sent = [msgspec.msgpack.decode(data, type=HelpRequest) for _, data in first + later]
    assert [m.seq for m in sent] == [0, 1, 2]
    assert all(m.tick > 1 for m in sent[len(first) :]), "a deferred message says when it really went out"
    assert all(len(data) <= 120 for _, data in first)


def test_a_memory_beyond_the_state_budget_is_trimmed_below_it_and_every_dropped_message_counted() -> None:
    loop = CreatureLoop(persona("r1", "retriever"), Budget(state_bytes=1024), FaultPlan(), seed=3)
    ids = [MsgId("w2", 1, i) for i in range(200)]
    big = msgspec.structs.replace(loop.memory, seen=ids, deferred=[chirp("w2", i, 1) for i in range(200)])
    trimmed, size = loop._fit_state(big)
    assert size == loop._state_size(trimmed) <= 1024  # its bytes, less the run id of each waiting message
    # The newest ids stay (a duplicate copy comes within a latency of the first); the oldest waiting messages go.
    assert trimmed.seen == ids[-KEEP_SEEN:]
    assert trimmed.deferred == big.deferred[len(big.deferred) - len(trimmed.deferred) :]
    c = loop.counters()
    assert (c.state_overruns, c.inbox_dropped) == (1, 200 - len(trimmed.deferred))
    assert c.state_trims >= 2  # the duplicate ids went first, then the oldest waiting messages
    assert loop._fit_state(big) == (trimmed, size)  # the same memory is trimmed the same way


def test_a_memory_within_the_state_budget_is_kept_as_it_is() -> None:
    loop = CreatureLoop(persona("r1", "retriever"), Budget(), FaultPlan(), seed=3)
    mem = msgspec.structs.replace(loop.memory, seen=[MsgId("w2", 1, i) for i in range(200)])
    assert loop._fit_state(mem)[0] is mem and loop.counters().state_trims == 0


def test_frames_the_ops_left_cannot_carry_wait_in_the_outbox_but_the_first_always_goes() -> None:
    p = Persona(run=RUN, name="r3", kind="retriever", inc=1, seed=3, radius=16.0)
    loop = CreatureLoop(p, Budget(), FaultPlan(), seed=3)
    msgs = [HelpRequest(run=RUN, sender="r3", inc=1, seq=i, tick=1, episode=i, x=1, y=2) for i in range(3)]
    first, ops, cut = loop._send(1, msgs, ops=0)
    assert len(first) == 1 and cut and ops == (len(first[0][1]) - loop._run_bytes) // RF_BYTES_PER_OP
    assert loop.counters().rf_deferred == 2
    rest, _, cut = loop._send(2, [], ops=1000)
    assert len(rest) == 2 and not cut
    assert [msgspec.msgpack.decode(d, type=HelpRequest).seq for _, d in first + rest] == [0, 1, 2]


def test_messages_beyond_the_inbox_budget_wait_for_later_ticks_and_are_counted() -> None:
    loop = CreatureLoop(persona("r1", "retriever"), Budget(inbox=2), FaultPlan(), seed=3)
    for seq in range(5):
        loop.receive(chirp("w2", seq, 1))
    out = loop.step(tick(2), obs(2))
    assert len(out.act.delivered) == 5  # delivered when due, as the checker expects; handled two a tick
    assert [m.seq for m in loop.memory.deferred] == [2, 3, 4]
    loop.step(tick(3), obs(3))
    loop.step(tick(4), obs(4))
    assert loop.memory.deferred == [] and loop.counters().inbox_deferred == 3 + 1


def test_a_tick_the_ops_cannot_carry_is_degraded_and_counted_never_raised() -> None:
    loop = CreatureLoop(persona("r1", "retriever"), Budget(ops=1), FaultPlan(), seed=3)
    out = loop.step(tick(1), obs(1))
    c = loop.counters()
    assert out.act.plan == "over-budget" and (c.ops_overruns, c.plan_degraded) == (1, 1)


def test_no_budget_counts_the_run_id_so_a_run_behaves_the_same_under_any_id() -> None:
    sizes = []
    for run in ("r", "a-run-id-as-long-as-a-run-id-may-be-40ch"):
        p = Persona(run=run, name="r3", kind="retriever", inc=1, seed=3, radius=16.0)
        loop = CreatureLoop(p, Budget(rf_bytes=120, state_bytes=1024), FaultPlan(), seed=3)
        waiting = [Chirp(run=run, sender="w2", inc=1, seq=i, tick=1, x=i, y=0) for i in range(40)]
        memory, size = loop._fit_state(msgspec.structs.replace(loop.memory, deferred=waiting))
        msgs = [HelpRequest(run=run, sender="r3", inc=1, seq=i, tick=1, episode=i, x=1, y=2) for i in range(3)]
        sent, ops, _ = loop._send(1, msgs, ops=20)
        sizes.append((size, len(memory.deferred), len(sent), ops, loop.counters().state_trims))
    assert sizes[0] == sizes[1]


@pytest.mark.parametrize("faults", [False, True])
def test_the_tight_budget_scenario_runs_degraded_but_alive_in_process(faults: bool) -> None:
    sc = resolve_scenario("tight-budget")
    if faults:
        sc = msgspec.structs.replace(sc, faults=msgspec.structs.replace(sc.faults, loss=0.2, latency=(1, 3), dup=0.1))
    run = run_inproc(sc, 1)
    assert run.outcome == "done" and [(t.creature, t.status) for t in run.tasks] == [("r3", "done"), ("r1", "done")]
    assert [e for e in run.events if e.kind == "brain_error"] == []
    assert run.checks.safety.violations == [] and run.checks.rf_delivery.violations == []
    total = {k: sum(getattr(c, k) for c in run.counters.values()) for k in OVERRUNS}
    assert all(total[k] > 0 for k in OVERRUNS), total  # every budget bound somewhere
    assert run_inproc(sc, 1).trace_digest == run.trace_digest  # the same seed, the same run


def test_with_a_radio_range_a_message_waits_for_its_ticks_links_and_the_brain_never_sees_them(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    plan = FaultPlan(radio=Radio(range=300.0, certain=100.0))
    loop = CreatureLoop(persona(), Budget(), plan, seed=3)
    seen: list[Observation] = []
    real = loop_module.decide

    def spy(obs: Observation, *args: object) -> object:
        seen.append(obs)
        return real(obs, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(loop_module, "decide", spy)
    # Heard before the creature has tick 1's observation: decided only once it knows whom it could hear then.
    loop.receive(chirp("w2", 0, 1))
    loop.receive(chirp("w3", 0, 1))
    out1 = loop.step(tick(1), obs_with_links(1, [Link("w2", 0.0)]))
    assert out1.faults is not None
    assert {(d.msg.sender, d.cause) for d in out1.faults.items} == {("w2", "deliver"), ("w3", "out_of_range")}
    assert loop.step(tick(2), obs_with_links(2, [])).act.delivered == [MsgId("w2", 1, 0)]
    assert [o.links for o in seen] == [[], []]


def obs_with_links(t: int, links: list[Link]) -> Observation:
    return msgspec.structs.replace(obs(t), links=links)


def test_a_restarted_incarnation_that_hears_its_first_ticks_rf_before_the_tick_awaits_nothing_sent_before_it() -> None:
    # w2 had sent seqs 0-2 before this incarnation listened; seq 3, of the first tick itself, came first.
    loop = CreatureLoop(persona(), Budget(), FaultPlan(), seed=3)
    loop.receive(chirp("w2", 3, 100))
    assert loop.missing(tick(100, sent=[SentCount("w2", 1, 3)])) == 0
    loop.step(tick(100, sent=[SentCount("w2", 1, 3)]), obs(100))
    assert loop.missing(tick(101, sent=[SentCount("w2", 1, 5)])) == 1  # seq 4: sent while it listened
    loop.receive(chirp("w2", 4, 100))
    assert loop.missing(tick(101, sent=[SentCount("w2", 1, 5)])) == 0


def test_a_message_heard_before_its_tick_is_decided_on_the_plan_that_tick_brings() -> None:
    from protocol.faults import LinkPhase

    loop = CreatureLoop(persona("w1"), Budget(), FaultPlan(), seed=3)
    loop.step(tick(1), obs(1))
    loop.receive(chirp("w2", 0, 1))  # sent in tick 1, which this creature has acted on: decided now
    loop.receive(chirp("w2", 1, 2))  # sent in tick 2, heard first: an operator may have changed the faults there
    lossy = FaultPlan(phases=[LinkPhase(start=2, loss=1.0)])
    t2 = msgspec.structs.replace(tick(2), faults=lossy)
    out = loop.step(t2, obs(2))
    assert out.act.delivered == [MsgId("w2", 1, 0)]
    assert out.faults is not None
    assert [(i.msg.seq, i.cause) for i in out.faults.items] == [(0, "deliver"), (1, "loss")]
    # A message of tick 1 that comes late is decided on the newest plan, which decides tick 1 as the old one did.
    loop.receive(chirp("w2", 2, 1))
    out = loop.step(msgspec.structs.replace(tick(3), faults=lossy), obs(3))
    assert out.faults is not None and [(i.msg.seq, i.cause) for i in out.faults.items] == [(2, "deliver")]
    assert loop.plan == lossy


def test_with_a_radio_range_a_creature_sends_to_those_in_range_and_waits_only_for_what_it_is_owed() -> None:
    from protocol.messages import SentRange

    plan = FaultPlan(radio=Radio(range=300.0, certain=100.0))
    loop = CreatureLoop(persona(), Budget(), plan, seed=3)
    everyone = [SentCount("w2", 1, 5), SentCount("w3", 1, 9)]  # the public manifest counts every sender's
    first = loop.step(tick(1), obs_with_links(1, [Link("w2", 0.0), Link("w3", 0.5)]))
    assert first.to == ("w2", "w3")  # links are symmetric: whom it hears is who hears it
    owed = msgspec.structs.replace(obs_with_links(2, [Link("w2", 0.0)]), owed=[SentRange("w2", 1, 3, 2)])
    t2 = tick(2, sent=everyone)
    assert loop.unheard(t2, owed) == {"w2.1": 2}  # not w3's 9, nor w2's seqs 0-2, sent out of range
    loop.receive(chirp("w2", 4, 1))
    assert loop.missing(t2, owed) == 1
    loop.receive(chirp("w2", 3, 1))
    assert loop.missing(t2, owed) == 0
    out = loop.step(t2, owed)
    assert out.to == ("w2",) and out.act.delivered == [MsgId("w2", 1, 3), MsgId("w2", 1, 4)]
    # What was owed is settled: the seqs below it, sent where this creature was not, are not awaited later.
    later = msgspec.structs.replace(obs_with_links(3, []), owed=[SentRange("w2", 1, 7, 1)])
    assert loop.unheard(tick(3, sent=everyone), later) == {"w2.1": 1}
    assert loop.links[("w2", 1)].contiguous == 5 and not loop.links[("w2", 1)].ahead
