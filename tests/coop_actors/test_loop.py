"""The budgeted control loop: reception, the injector, delivery order and the three budgets."""

from __future__ import annotations

import msgspec

from coop_actors.behaviours import Persona
from coop_actors.loop import CreatureLoop
from protocol.codec import encode
from protocol.faults import FaultPlan, decide
from protocol.messages import Chirp, HelpRequest, MsgId, Observation, SentCount, Tick
from protocol.scenario import Budget

RUN = "loop-1"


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
    first = loop._send(1, msgs)
    assert 0 < len(first) < 3
    assert loop.counters().rf_deferred == 3 - len(first)
    later = loop._send(2, []) + loop._send(3, [])
    sent = [msgspec.msgpack.decode(data, type=HelpRequest) for _, data in first + later]
    assert [m.seq for m in sent] == [0, 1, 2]
    assert all(m.tick > 1 for m in sent[len(first) :]), "a deferred message says when it really went out"
    assert all(len(data) <= 120 for _, data in first)


def test_a_memory_beyond_the_state_budget_is_trimmed_and_counted_never_raised() -> None:
    loop = CreatureLoop(persona("r1", "retriever"), Budget(state_bytes=1024), FaultPlan(), seed=3)
    big = msgspec.structs.replace(loop.memory, deferred=[chirp("w2", i, 1) for i in range(200)])
    trimmed, size = loop._fit_state(big)
    assert size == len(encode(trimmed))
    assert size < len(encode(big))
    assert loop.counters().state_overruns == 1
