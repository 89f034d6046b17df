"""The brain under budgets and bad radio: deferral, duplicates, envelopes, and never raising."""

from __future__ import annotations

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coop_actors.behaviours import (
    Claim,
    Memory,
    Note,
    Persona,
    Relay,
    Rescue,
    Task,
    decide,
    initial_memory,
    persona_from_spec,
    trim_memory,
)
from coop_actors.behaviours import brain as brain_module
from coop_actors.behaviours.tunables import (
    COST_ITEM,
    COST_MESSAGE,
    COST_NOTE,
    COST_PING,
    COST_PRECONDITION,
    HOP_TIMEOUT,
    KEEP_SEEN,
    MAX_DEFERRED,
)
from protocol.codec import act_codec, encode, rf_codec
from protocol.messages import (
    Act,
    Chirp,
    HelpCancel,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpProgress,
    HelpRequest,
    LocateReply,
    LocateRequest,
    MsgId,
    Observation,
    Ping,
    Retrieve,
    VisionResult,
)
from protocol.scenario import Budget, CreatureSpec
from protocol.wire import MAX_NAME

RUN = "t1"
NAMES = ["Ann", "Bob", "Cat", "R1"]


def _ask(sender, seq, obj="Cyl1"):
    return LocateRequest(run=RUN, sender=sender, inc=0, seq=seq, tick=0, to="Cat", origin=sender, object=obj)


def test_an_exhausted_ops_budget_defers_the_rest_of_the_inbox_in_order(kit):
    p = kit.persona("Cat", kind="beacon")
    inbox = [_ask(f"S{i}", 0) for i in range(10)]
    roster = ["Cat", *(f"S{i}" for i in range(10))]
    out, mem = decide(kit.obs(1), inbox, roster, Memory(), p, 250)
    assert 0 < out.deferred < 10 and out.ops <= 250
    handled = 10 - out.deferred
    assert mem.deferred == inbox[handled:]
    assert [r.upstream for r in mem.relays] == [f"S{i}" for i in range(handled)]
    again = decide(kit.obs(1), inbox, roster, Memory(), p, 250)
    assert again == (out, mem)  # deterministic
    late = _ask("S0", 1, "Cyl2")
    out2, mem2 = decide(kit.obs(2), [late], roster, mem, p, 4000)
    assert out2.deferred == 0 and mem2.deferred == []
    assert [r.upstream for r in mem2.relays] == [*(f"S{i}" for i in range(10)), "S0"]  # the deferred first


def test_ops_are_charged_by_the_work_done(kit):
    beacon = kit.persona("Cat", kind="beacon")
    quiet, _ = decide(kit.obs(1), [], NAMES, Memory(), beacon, 4000)
    chirps = [Chirp(run=RUN, sender="Ann", inc=0, seq=i, tick=0, x=0, y=0) for i in range(7)]
    busy, _ = decide(kit.obs(1), chirps, NAMES, Memory(), beacon, 4000)
    assert busy.ops - quiet.ops == 7 * COST_MESSAGE  # every message decoded costs, even one that is not for it
    short = msgspec.structs.replace(_ask("Ann", 0), visited=["Ann"])
    long = msgspec.structs.replace(short, visited=["Ann", "Bob", "Dan", "Eve", "Fay"])
    one, _ = decide(kit.obs(1), [short], NAMES, Memory(), beacon, 4000)
    five, _ = decide(kit.obs(1), [long], NAMES, Memory(), beacon, 4000)
    assert five.ops - one.ops == 4 * COST_ITEM  # and a handler pays for the visited list it copies
    w = kit.persona("W1", kind="wanderer", chirp_every=0)
    notes = Memory(notes=[Note("UNKNOWN", 0, 0, 1, 1)] * 5, sensings=5)
    clear, _ = decide(kit.obs(1), [], ["W1"], notes, w, 4000)
    pinged, _ = decide(kit.obs(1, proximity=kit.ping(0)), [], ["W1"], notes, w, 4000)
    assert pinged.ops - clear.ops == COST_PING + COST_NOTE * 6 - COST_PRECONDITION  # a reading, a note, no wander


def _heading_east(kit, speed: int, **kw):
    return msgspec.structs.replace(kit.obs(3, **kw), heading=90, speed=speed)


def test_a_plan_step_it_cannot_afford_keeps_the_last_heading_at_caution_speed_and_resumes_later(kit):
    task = Task(kind="retrieve", started=0, old=(0, 0), object="Cyl1", target=(100, 0), located_tick=0)
    mem = Memory(task=task)
    out, kept = decide(_heading_east(kit, 5), [], ["R1"], mem, kit.persona(), 10)
    assert (out.plan, out.heading, out.speed, out.degraded, out.cut) == ("over-budget", None, 1, True, True)
    assert kept.task == task and kept.marks == mem.marks  # nothing of the task was half done
    out, _ = decide(_heading_east(kit, 1), [], ["R1"], kept, kit.persona(), 4000)
    assert (out.plan, out.heading, out.degraded) == ("still-trying", 0, False)


def test_a_creature_that_stood_still_stays_still_when_it_cannot_afford_its_plan(kit):
    out, _ = decide(_heading_east(kit, 0), [], ["R1"], Memory(), kit.persona(), 10)
    assert (out.plan, out.speed) == ("over-budget", 0)


@pytest.mark.parametrize("kind", ["retriever", "wanderer"])
def test_survival_is_never_skipped_however_small_the_budget(kit, kind):
    p = kit.persona("R1", kind=kind)
    out, _ = decide(_heading_east(kit, 5, proximity=kit.ping(0)), [], ["R1"], Memory(), p, 1)
    assert (out.heading, out.speed) == (180, 1)  # straight away from the obstruction at caution speed


def test_messages_beyond_the_inbox_limit_wait_in_order_without_counting_as_an_ops_overrun(kit):
    p = kit.persona("Cat", kind="beacon")
    inbox = [_ask(f"S{i}", 0) for i in range(10)]
    roster = ["Cat", *(f"S{i}" for i in range(10))]
    out, mem = decide(kit.obs(1), inbox, roster, Memory(), p, 4000, inbox_limit=3)
    assert (out.deferred, out.cut) == (7, False) and mem.deferred == inbox[3:]
    assert [r.upstream for r in mem.relays] == ["S0", "S1", "S2"]


def test_a_backlog_past_its_cap_drops_the_oldest_messages_and_says_how_many(kit):
    old = [Chirp(run=RUN, sender="Ann", inc=0, seq=i, tick=0, x=0, y=0) for i in range(MAX_DEFERRED)]
    new = [Chirp(run=RUN, sender="Bob", inc=0, seq=i, tick=1, x=0, y=0) for i in range(5)]
    out, mem = decide(kit.obs(1), new, NAMES, Memory(deferred=old), kit.persona("Cat", kind="beacon"), 4000, 1)
    assert (out.deferred, out.dropped) == (MAX_DEFERRED, 4)
    assert mem.deferred == [*old[5:], *new]  # one handled, the four oldest of the rest dropped


def test_upkeep_it_cannot_afford_waits_a_tick_and_then_fires(kit):
    first = MsgId("Cat", 0, 0)
    relay = Relay(
        key=0,
        origin="Ann",
        upstream="Ann",
        upstream_ids=[MsgId("Ann", 0, 0)],
        object="Cyl1",
        at=None,
        visited=["Ann", "Cat"],
        hops=1,
        state="waiting",
        started=0,
        to="Dan",
        hop_first=first,
        tries=1,
        sent_tick=0,
        attempts=[first],
        current=[first],
    )
    mem = Memory(relays=[relay], next_seq=1, next_key=1)
    now, roster, p = HOP_TIMEOUT + 1, ["Ann", "Cat", "Dan"], kit.persona("Cat", kind="beacon")
    out, later = decide(kit.obs(now), [], roster, mem, p, 4)
    assert (out.upkeep_waited, out.rf) == (True, []) and later == mem
    out, _ = decide(kit.obs(now + 1), [], roster, later, p, 4000)
    assert [(m.to, m.cause) for m in out.rf if isinstance(m, LocateRequest)] == [("Dan", first)]  # the retry


def test_a_duplicated_claim_is_confirmed_once(kit):
    rescue = Rescue(episode=1, x=5, y=5, request_id=MsgId("R1", 0, 0), request_tick=0)
    task = Task(kind="retrieve", started=0, old=(0, 0), object="Cyl1", target=(50, 0), located_tick=0)
    claim = HelpClaim(run=RUN, sender="H1", inc=0, seq=3, tick=1, to="R1", episode=1, cause=MsgId("R1", 0, 0))
    p = kit.persona("R1")
    out, mem = decide(kit.obs(2), [claim, claim], ["H1", "R1"], Memory(task=task, rescue=rescue), p, 4000)
    assert len([m for m in out.rf if isinstance(m, HelpConfirm)]) == 1
    out, _ = decide(kit.obs(3), [claim], ["H1", "R1"], mem, p, 4000)
    assert [m for m in out.rf if isinstance(m, HelpConfirm)] == []


def test_messages_addressed_to_others_and_own_echoes_are_ignored(kit):
    other = _ask("Ann", 0)
    mine = LocateRequest(run=RUN, sender="Bob", inc=0, seq=0, tick=0, to="Bob", origin="Bob", object="X")
    out, mem = decide(kit.obs(1), [other, mine], ["Ann", "Bob", "Cat"], Memory(), kit.persona("Bob"), 4000)
    assert out.rf == [] and mem.relays == [] and mem.seen == []


def test_every_message_carries_the_envelope_with_contiguous_seqs(kit):
    p = kit.persona("W1", kind="wanderer")
    mem, seqs = initial_memory(p), []
    for t in range(45):
        out, mem = decide(kit.obs(t), [], ["W1"], mem, p, 4000)
        for m in out.rf:
            assert (m.run, m.sender, m.inc, m.tick) == (RUN, "W1", 0, t)
            seqs.append(m.seq)
    assert seqs == list(range(len(seqs))) and len(seqs) == 5


def test_trimming_drops_the_least_needed_memories_first_and_the_oldest_of_each() -> None:
    notes = [Note("UNKNOWN", i, i, i, i) for i in range(12)]
    own = Relay(
        key=0,
        origin="R1",
        upstream=None,
        upstream_ids=[],
        object="Cyl1",
        at=None,
        visited=["R1"],
        hops=0,
        state="waiting",
        started=0,
    )
    task = Task(kind="retrieve", started=0, old=(0, 0), object="Cyl1", locate_key=0)
    mem = Memory(
        notes=notes,
        seen=[MsgId("A", 0, i) for i in range(200)],
        deferred=[_ask("A", i) for i in range(50)],
        relays=[own],
        task=task,
    )
    passes = [mem]
    while (nxt := trim_memory(passes[-1])) is not passes[-1]:
        assert len(encode(nxt)) < len(encode(passes[-1]))
        passes.append(nxt)
    first = passes[1]
    assert first.seen == mem.seen[100:] and first.deferred == mem.deferred and first.notes == notes
    down_to_newest = next(i for i, m in enumerate(passes) if len(m.seen) == KEEP_SEEN)
    gone = [next(i for i, m in enumerate(passes) if not getattr(m, f)) for f in ("deferred", "notes", "relays")]
    no_ids = next(i for i, m in enumerate(passes) if not m.seen)
    # Duplicate ids down to the newest few, then what others asked, its own senses, its own locate; the
    # newest ids last of all (without them a duplicate copy would be handled twice).
    assert down_to_newest < gone[0] and gone == sorted(gone) and no_ids > gone[-1]
    assert passes[gone[-1]].seen == mem.seen[-KEEP_SEEN:]
    assert passes[-1].task == msgspec.structs.replace(task, locate_key=-1)  # the task will ask again
    assert [trim_memory(m) for m in passes] == [*passes[1:], passes[-1]]  # deterministic


def test_a_memory_with_nothing_left_to_drop_fits_the_smallest_state_budget() -> None:
    big, name, xy = 2**31 - 1, "N" * MAX_NAME, (-32768, -32768)
    mid = MsgId(name, 65535, 2**32 - 1)
    task = Task(
        kind="retrieve",
        started=big,
        old=xy,
        object=name,
        target=xy,
        goal=xy,
        phase="home",
        grasped=True,
        grasp_tick=big,
        usurped_until=big,
        refusals=big,
        locate_key=big,
        located_tick=big,
        next_locate=big,
        locate_fails=big,
        helping=name,
        help_inc=big,
        help_episode=big,
        help_cause=mid,
        progress_tick=big,
        done_sent=True,
    )
    rescue = Rescue(
        episode=big,
        x=-32768,
        y=-32768,
        request_id=mid,
        request_tick=big,
        dist=1 / 3,
        resends=big,
        helper=name,
        confirm_cause=mid,
        progress_tick=big,
    )
    claim = Claim(requester=name, requester_inc=big, episode=big, request_id=mid, x=0, y=0, heard=xy, tick=big)
    mem = Memory(
        next_seq=big,
        asleep=True,
        sensings=big,
        task=task,
        marks_target=xy,
        last_move_to=big,
        episodes=big,
        help_requests=big,
        rescue=rescue,
        claim=claim,
        next_key=big,
        sensing=big,
        wander_dir=big,
        wander_tick=big,
        chirp_tick=big,
    )
    bare = trim_memory(mem)
    assert bare.claim is None and trim_memory(bare) is bare
    smallest = next(f.type.ge for f in msgspec.inspect.type_info(Budget).fields if f.name == "state_bytes")
    assert len(encode(bare)) <= smallest


def test_a_helper_whose_identify_request_was_forgotten_ends_its_help_cleanly(kit) -> None:
    task = Task(kind="help", started=0, old=(0, 0), helping="R2", help_episode=1, help_cause=MsgId("R2", 0, 0))
    out, mem = decide(kit.obs(5), [], ["R1", "R2"], Memory(task=task), kit.persona(), 4000)
    assert [(e.kind, e.reason) for e in out.events] == [("help_done", "state_budget")] and mem.task is None
    assert [(m.to, m.success) for m in out.rf if isinstance(m, HelpDone)] == [("R2", False)]


def test_a_persona_comes_from_its_scenario_entry():
    spec = CreatureSpec(name="B1", kind="beacon", x=0, y=0, radius=4, vision_range=300)
    p = persona_from_spec(spec, "r1", 2, 9)
    assert (p.name, p.kind, p.inc, p.seed, p.radius, p.has_vision) == ("B1", "beacon", 2, 9, 4, True)


def test_a_brain_fault_is_reported_instead_of_raised(kit, monkeypatch):
    def boom(ctx):
        raise ZeroDivisionError

    monkeypatch.setattr(brain_module.retrieval, "step", boom)
    mem = Memory(next_seq=4)
    out, kept = decide(kit.obs(1), [], ["R1"], mem, kit.persona(), 4000)
    assert (
        kept is mem
        and out.rf == []
        and [(e.kind, e.reason) for e in out.events] == [("brain_error", "ZeroDivisionError")]
    )


# ---------------------------------------------------------------- properties

names = st.sampled_from(NAMES)
small = st.integers(-200, 200)
ids = st.builds(MsgId, names, st.integers(0, 2), st.integers(0, 30))
env = {
    "run": st.just(RUN),
    "sender": names,
    "inc": st.integers(0, 2),
    "seq": st.integers(0, 30),
    "tick": st.integers(0, 60),
}
rf_messages = st.one_of(
    st.builds(Chirp, **env, x=small, y=small),
    st.builds(
        LocateRequest,
        **env,
        to=names,
        origin=names,
        object=st.none() | st.sampled_from(["Cyl1", "Tri4"]),
        at_x=st.none() | small,
        at_y=st.none() | small,
        visited=st.lists(names, max_size=4),
        hops=st.integers(0, 14),
        cause=st.none() | ids,
    ),
    st.builds(
        LocateReply,
        **env,
        to=names,
        cause=ids,
        found=st.booleans(),
        object=st.none() | st.just("Cyl1"),
        x=small,
        y=small,
    ),
    st.builds(HelpRequest, **env, episode=st.integers(0, 3), x=small, y=small),
    st.builds(HelpClaim, **env, to=names, episode=st.integers(0, 3), cause=ids),
    st.builds(HelpConfirm, **env, helper=names, episode=st.integers(0, 3), cause=ids),
    st.builds(HelpProgress, **env, to=names, episode=st.integers(0, 3)),
    st.builds(HelpDone, **env, to=names, episode=st.integers(0, 3), success=st.booleans()),
    st.builds(HelpCancel, **env, episode=st.integers(0, 3)),
)
visions = st.builds(
    VisionResult,
    request=st.sampled_from(["locate", "identify", "odd"]),
    found=st.booleans(),
    object=st.none() | st.just("Cyl1"),
    x=small,
    y=small,
    reason=st.sampled_from(["", "moving", "obstructed", "not_found"]),
    obstructed_by=st.lists(st.just("Block2"), max_size=2),
)
commands = st.builds(
    Retrieve,
    run=st.just(RUN),
    sender=st.just("world"),
    inc=st.just(0),
    seq=st.just(0),
    tick=st.just(0),
    creature=names,
    object=st.sampled_from(["Cyl1", "Tri4"]),
)
ticks = st.fixed_dictionaries(
    {
        "x": small,
        "y": small,
        "holding": st.none() | st.sampled_from(["Cyl1", "Tri4"]),
        "proximity": st.none() | st.builds(Ping, st.integers(0, 359), st.integers(0, 40)),
        "vision": st.lists(visions, max_size=2),
        "commands": st.lists(commands, max_size=1),
        "inbox": st.lists(rf_messages, max_size=6),
    }
)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(["retriever", "beacon", "wanderer"]),
    steps=st.lists(ticks, min_size=1, max_size=25),
    ops=st.sampled_from([1, 30, 120, 4000]),
    inbox_limit=st.sampled_from([None, 1, 3]),
)
def test_decide_never_raises_and_always_speaks_valid_wire_messages_under_any_budget(kind, steps, ops, inbox_limit):
    p = Persona(run=RUN, name="R1", kind=kind, inc=0, seed=1, radius=10, arm_length=20, has_vision=kind == "beacon")
    mem, seq = initial_memory(p), 0
    for t, s in enumerate(steps):
        o = Observation(
            run=RUN,
            sender="world",
            inc=0,
            seq=t,
            tick=t,
            heading=0,
            speed=0,
            **{k: v for k, v in s.items() if k != "inbox"},
        )
        out, new = decide(o, s["inbox"], NAMES, mem, p, ops, inbox_limit)
        assert decide(o, s["inbox"], NAMES, mem, p, ops, inbox_limit) == (out, new)  # pure: same inputs, same answer
        assert all(e.kind != "brain_error" for e in out.events)
        assert out.degraded == (out.plan == "over-budget") and out.deferred == len(new.deferred)
        for m in out.rf:
            assert rf_codec.decode(encode(m), RUN, "R1") == m and m.seq == seq
            seq += 1
        act = Act(
            run=RUN,
            sender="R1",
            inc=0,
            seq=t,
            tick=t,
            heading=out.heading,
            speed=out.speed,
            arm=out.arm,
            sense=out.sense,
            events=out.events,
            ops=out.ops,
            plan=out.plan,
        )
        act_codec.decode(encode(act), RUN, "R1")
        assert msgspec.msgpack.decode(encode(new), type=Memory) == new
        mem = new
