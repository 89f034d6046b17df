"""The live feed: what it makes of the bus's samples, without a bus (the samples are encoded by hand)."""

from __future__ import annotations

import asyncio
from typing import Any

import msgspec

from coop_actors.view.live import LiveFeed
from coop_actors.view.scene import Member
from protocol.codec import encode
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import (
    BodyPose,
    Event,
    FaultDecisions,
    FaultItem,
    MsgId,
    ObjectPose,
    Observation,
    Ping,
    Verdict,
    Verdicts,
    WorldFrame,
)

RUN = "live-1-abcdef"
K = Keys(RUN)


def env(sender: str, tick: int, inc: int = 0) -> dict[str, Any]:
    return {"run": RUN, "sender": sender, "inc": inc, "seq": tick, "tick": tick}


def frame(t: int, events: list[Event] | None = None) -> bytes:
    bodies = [
        BodyPose("r3", -100 + t, 0, 0, 16, False, 0, None, True),
        BodyPose("b1", 150, 0, 0, 6, False, 0, None, True),
    ]
    objects = [ObjectPose("Block2", "block", 20, 60, 0, 0, None)]
    return encode(WorldFrame(**env("world", t), radius=200, bodies=bodies, objects=objects, events=events or []))


class Rejects:
    def __init__(self) -> None:
        self.seen: list[tuple[str, str]] = []

    def __call__(self, topic: str, key: str, exc: DecodeError, size: int) -> None:
        self.seen.append((key, exc.reason))


def feed() -> tuple[LiveFeed, Rejects]:
    rejects = Rejects()
    return LiveFeed(RUN, {"r3": Member("retriever", 40.0)}, rejects), rejects


async def test_before_the_first_frame_there_is_no_scene_and_nothing_to_check_controls_against() -> None:
    f, _ = feed()
    assert f.scene_bytes() is None and f.facts() is None


async def test_a_frame_makes_a_scene_with_the_followed_creatures_rings_and_its_events_in_order() -> None:
    f, _ = feed()
    f.following = {"r3"}
    f.on_raw(K.trace_world, frame(1, [Event(tick=1, kind="task_started", creature="r3", object="Block2")]))
    obs = Observation(**env("world", 2), x=-99, y=0, heading=0, speed=1, to="r3", proximity=Ping(0, 40))
    f.on_raw(K.obs("r3"), encode(obs))
    f.on_raw(K.trace_world, frame(2, [Event(tick=2, kind="stuck", creature="r3", object="Block2")]))
    version, data = f.scene_bytes() or (0, b"")
    scene = msgspec.json.decode(data)
    assert version == f.version == 2 and scene["type"] == "scene" and scene["tick"] == 2
    r3 = next(b for b in scene["bodies"] if b["name"] == "r3")
    assert r3["x"] == -98 and r3["ring"] == {"angle": 0, "distance": 40} and r3["kind"] == "retriever"
    assert scene["trails"]["r3"] == [[-99, 0], [-98, 0]]
    events, cursor = f.events_since(0)
    assert [e["kind"] for e in events] == ["task_started", "stuck"] and cursor == 2
    assert f.events_since(cursor) == ([], 2)
    assert f.scene_bytes() == (version, data)  # built once per version
    f.following = set()  # no page has it selected any more: its old ring is not shown as if it were current
    f.on_raw(K.trace_world, frame(3))
    scene = msgspec.json.decode((f.scene_bytes() or (0, b""))[1])
    assert next(b for b in scene["bodies"] if b["name"] == "r3")["ring"] is None


async def test_counters_are_counted_from_the_injectors_decisions() -> None:
    f, _ = feed()
    items = [
        FaultItem(MsgId("r3", 1, 0), "locate_req", 1, [2], "deliver"),
        FaultItem(MsgId("r3", 1, 1), "locate_req", 1, [2, 3], "duplicate"),
        FaultItem(MsgId("r3", 1, 2), "help_req", 1, [], "loss"),
    ]
    f.on_raw(K.trace_faults("b1"), encode(FaultDecisions(**env("b1", 1, inc=1), receiver="b1", items=items)))
    f.on_raw(K.trace_world, frame(3))
    scene = msgspec.json.decode((f.scene_bytes() or (0, b""))[1])
    counters = {b["name"]: b["counters"] for b in scene["bodies"]}
    assert counters["b1"] == {"rf_sent": 0, "rf_delivered": 2, "rf_dropped": 1, "rf_duplicated": 1}
    assert counters["r3"]["rf_sent"] == 3
    assert scene["tally"] == {"deliver": 1, "duplicate": 1, "loss": 1}


async def test_the_facts_name_the_creatures_objects_and_tick_and_verdicts_end_the_run() -> None:
    f, _ = feed()
    f.on_raw(K.trace_world, frame(5, [Event(tick=5, kind="died", creature="b1")]))
    facts = f.facts()
    assert facts is not None
    assert (facts.tick, facts.radius, dict(facts.creatures)) == (5, 200.0, {"r3": True, "b1": False})
    assert round(facts.objects["Block2"], 2) == 28.28
    f.on_raw(K.trace_world, encode(Verdicts(**env("world", 5), outcome="done", failed=[Verdict("safety", 4, "x")])))
    facts = f.facts()
    assert (
        facts is not None
        and facts.ended == "done"
        and f.violations == [{"checker": "safety", "tick": 4, "detail": "x"}]
    )


async def test_a_payload_of_another_run_or_of_garbage_is_rejected_and_counted_never_raised() -> None:
    f, rejects = feed()
    other = WorldFrame(run="other-1-000000", sender="world", inc=0, seq=1, tick=1, radius=200)
    f.on_raw(K.trace_world, encode(other))
    f.on_raw(K.trace_faults("b1"), b"\x00garbage")
    f.on_raw(K.obs("r3"), b"\x00garbage")
    f.on_raw(K.trace_world, frame(1))
    assert f.scene_bytes() is not None  # the bad observation is dropped when the scene is built
    assert [reason for _key, reason in rejects.seen] == ["foreign_run", "malformed", "malformed"]


async def test_a_page_waiting_for_news_is_woken_by_the_next_frame() -> None:
    f, _ = feed()
    waiter = asyncio.ensure_future(f.wait_change(0, 5.0))
    await asyncio.sleep(0)
    assert not waiter.done()
    f.on_raw(K.trace_world, frame(1))
    await asyncio.wait_for(waiter, 1.0)


async def test_a_page_closed_after_its_run_ended_subscribes_to_nothing_on_the_closed_bus() -> None:
    from coop_actors.view.sources import ControlStats, LiveSource
    from protocol.transport import Bus, router_config

    run = "paper-1-abcdef"
    with Bus(router_config(["tcp/127.0.0.1:0"]), run) as bus:
        src = LiveSource(LiveFeed(run, {}, bus.rejects.reject), bus, "tcp/127.0.0.1:1", 0, ControlStats())
        src.follow(1, "r3")
        src.follow(2, "r3")
        assert set(src.observed) == {"r3"}
        src.close()  # the run ended: what the view does before its bus closes
    src.follow(1, None)  # a page closing now (it used to raise "bus is not open" in the page's handler)
    assert src.following == {2: "r3"} and src.observed == {}
