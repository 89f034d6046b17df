"""The brain under budgets and bad radio: deferral, duplicates, envelopes, and never raising."""

from __future__ import annotations

import msgspec
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from coop_actors.behaviours import (
    Memory,
    Note,
    Persona,
    Rescue,
    Task,
    decide,
    initial_memory,
    persona_from_spec,
    trim_memory,
)
from coop_actors.behaviours import brain as brain_module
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
from protocol.scenario import CreatureSpec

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


def test_trimming_memory_shrinks_it_deterministically():
    notes = [Note("UNKNOWN", i, i, i, i) for i in range(12)]
    mem = Memory(notes=notes, seen=[MsgId("A", 0, i) for i in range(200)], deferred=[_ask("A", i) for i in range(50)])
    small = trim_memory(mem)
    assert len(encode(small)) < len(encode(mem)) and small == trim_memory(mem)
    assert small.notes == notes[6:] and small.deferred == mem.deferred[25:]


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
@given(kind=st.sampled_from(["retriever", "beacon", "wanderer"]), steps=st.lists(ticks, min_size=1, max_size=25))
def test_decide_never_raises_and_always_speaks_valid_wire_messages(kind, steps):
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
        out, new = decide(o, s["inbox"], NAMES, mem, p, 4000)
        assert decide(o, s["inbox"], NAMES, mem, p, 4000) == (out, new)  # pure: same inputs, same answer
        assert all(e.kind != "brain_error" for e in out.events)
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
