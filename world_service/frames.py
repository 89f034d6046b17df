"""World frames for the trace and observer annotations (pure)."""

from __future__ import annotations

import math
from collections.abc import Sequence

from protocol.messages import BodyPose, Event, Link, ObjectPose, SentRange, WorldFrame
from protocol.radio import Radio, frame_links
from protocol.scenario import Scenario
from protocol.wire import to_degrees, to_int16
from world_service.state import WorldState, initial_state

__all__ = ["frame_of", "links_before", "links_of", "nearest_object", "poses_of"]


def poses_of(state: WorldState) -> tuple[list[BodyPose], list[ObjectPose]]:
    """Every body's and object's pose as a frame records it (whole units and degrees)."""
    bodies = [
        BodyPose(
            b.name,
            to_int16(b.x),
            to_int16(b.y),
            to_degrees(b.heading),
            max(1, round(b.radius)),
            b.arm_extended,
            to_degrees(b.arm_direction),
            b.holding,
            b.alive,
        )
        for b in state.bodies
    ]
    objects = [
        ObjectPose(
            o.name, o.shape, max(1, round(o.size)), to_int16(o.x), to_int16(o.y), to_degrees(o.heading), o.held_by
        )
        for o in state.objects
    ]
    return bodies, objects


def frame_of(run: str, state: WorldState, events: list[Event], plans: dict[str, str]) -> WorldFrame:
    """The wire frame of a state: every pose, arm and grasp, with the tick's events."""
    bodies, objects = poses_of(state)
    return WorldFrame(
        run=run,
        sender="world",
        inc=0,
        seq=state.tick,
        tick=state.tick,
        radius=max(1, round(state.radius)),
        bodies=bodies,
        objects=objects,
        events=events,
        plans=plans,
    )


def nearest_object(state: WorldState, x: float, y: float) -> str | None:
    """The object whose centre is nearest (x, y), for naming an obstacle a creature only knows as UNKNOWN."""
    best: tuple[float, str] | None = None
    for o in state.objects:
        d = math.hypot(o.x - x, o.y - y)
        if best is None or (d, o.name) < best:
            best = (d, o.name)
    return best[1] if best else None


def links_of(radio: Radio, state: WorldState, receivers: Sequence[str]) -> dict[str, list[Link]]:
    """Whom each receiver can hear in this state, from its frame's poses (none listed: the radio has no range)."""
    return frame_links(radio, *poses_of(state), receivers=receivers) if radio.on else {}


def links_before(radio: Radio, before: WorldFrame | None, scenario: Scenario) -> dict[str, list[Link]]:
    """Whom each creature could hear when a tick began: from the frame before it, or the scenario's start."""
    poses = (before.bodies, before.objects) if before is not None else poses_of(initial_state(scenario))
    return frame_links(radio, *poses)


def owed_of(
    sent: dict[tuple[str, int, int], tuple[int, int]], reach: dict[tuple[str, int], dict[str, float]]
) -> dict[str, list[SentRange]]:
    """Per receiver, the messages sent where it could hear them: (sender, inc, first) -> (count, send tick) in."""
    owed: dict[str, list[SentRange]] = {}
    for (sender, inc, first), (count, tick) in sorted(sent.items()):
        for receiver in sorted(reach.get((sender, tick), {})):
            owed.setdefault(receiver, []).append(SentRange(sender, inc, first, count))
    return owed
