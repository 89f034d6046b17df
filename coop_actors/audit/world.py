"""Checkers of what the world saw, read from its frames and observations: tasks, objects, sensing.

Frames carry poses rounded to whole units and degrees, so geometric tests allow ROUNDING of slack.
"""

from __future__ import annotations

import math

from coop_actors.audit.transcript import Transcript
from protocol.messages import MoveTo, ObjectPose, Retrieve, WorldFrame
from protocol.radio import circumradius
from protocol.summary import Finding
from world_service.geometry import distance_to_object, object_footprint, penetration
from world_service.state import Obj

__all__ = ["check_objects", "check_sensing", "check_tasks", "object_of"]

ROUNDING = 1.5  # frames hold whole units and degrees: this much slack in every geometric test
SLACK = 1e-6  # a prefilter keeps this much more than its exact test would, against rounding
RELEASE_WITHIN = 2  # ticks after task_done within which the world must show the object let go


def object_of(p: ObjectPose) -> Obj:
    """The world's object a frame's pose shows (whole units)."""
    return Obj(p.name, p.shape, float(p.size), float(p.x), float(p.y), float(p.heading), p.held_by)  # type: ignore[arg-type]


def check_objects(tr: Transcript) -> list[Finding]:
    """objects: objects do not overlap each other, none leaves the work area, each has at most one holder.

    Under the paper's grasp rule several creatures may hold one object (the tug-of-war): that is no finding.
    """
    out: list[Finding] = []
    exclusive = tr.scenario.grasp == "exclusive"
    reported: set[tuple[str, str]] = set()  # one finding per pair or object and kind: the first tick says it
    for t in sorted(tr.frames):
        f = tr.frames[t]
        objs = [object_of(p) for p in f.objects]
        feet = [object_footprint(o) for o in objs]
        for i, a in enumerate(objs):
            reach = math.hypot(a.x, a.y) + feet[i].r
            if reach > f.radius + ROUNDING and ("area", a.name) not in reported:
                corners = feet[i].verts
                if a.shape == "cylinder" or any(math.hypot(x, y) > f.radius + ROUNDING for x, y in corners):
                    reported.add(("area", a.name))
                    out.append(Finding("objects", t, f"{a.name} leaves the work area", [], []))
            for j in range(i + 1, len(objs)):
                b = objs[j]
                if math.hypot(a.x - b.x, a.y - b.y) >= feet[i].r + feet[j].r:
                    continue
                if penetration(feet[i], feet[j]) > ROUNDING and (a.name, b.name) not in reported:
                    reported.add((a.name, b.name))
                    out.append(Finding("objects", t, f"{a.name} and {b.name} overlap", [], []))
        holders: dict[str, list[str]] = {}
        for bp in f.bodies:
            if bp.holding is not None:
                holders.setdefault(bp.holding, []).append(bp.name)
        for name, who in holders.items():
            if exclusive and len(who) > 1 and ("holders", name) not in reported:
                reported.add(("holders", name))
                out.append(Finding("objects", t, f"{name} held by {', '.join(sorted(who))} at once", sorted(who), []))
    return out


def _pose(f: WorldFrame | None, name: str) -> tuple[float, float] | None:
    if f is None:
        return None
    for b in f.bodies:
        if b.name == name:
            return float(b.x), float(b.y)
    return None


def check_tasks(tr: Transcript, retrieve_speed: float) -> list[Finding]:
    """tasks: a retrieve is done only with its object released at home; a move only once there and back again."""
    out: list[Finding] = []
    tasks: dict[str, tuple[Retrieve | MoveTo, int, tuple[float, float]]] = {}  # creature -> (command, tick, home)
    reach = retrieve_speed + ROUNDING
    # An act that came late (after a stalled loop) has its events taken but not its arm: its release comes
    # with the creature's next act, that many ticks later.
    late = {(e.creature, e.tick): e.hops or 0 for f in tr.frames.values() for e in f.events if e.kind == "late_act"}
    for (name, t), o in sorted(tr.obs.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        for cmd in o.commands:
            if isinstance(cmd, Retrieve | MoveTo):
                tasks[name] = (cmd, t, (float(o.x), float(o.y)))
        act = tr.acts.get(t, {}).get(name)
        if act is None or name not in tasks:
            continue
        for ev in act.events:
            if ev.kind != "task_done":
                continue
            if name not in tasks:
                continue  # a second done for one task: the first one closed it
            cmd, start, home = tasks.pop(name)
            here = (float(o.x), float(o.y))
            if math.dist(here, home) > reach:
                out.append(
                    Finding("tasks", t, f"{name} reported its task done {math.dist(here, home):.0f} from home", [name])
                )
                continue
            if isinstance(cmd, MoveTo):
                goal = (float(cmd.x), float(cmd.y))
                visited = any(
                    (p := _pose(tr.frames.get(k), name)) is not None and math.dist(p, goal) <= reach
                    for k in range(start, t + 1)
                )
                if not visited:
                    out.append(Finding("tasks", t, f"{name} reported its move done without reaching {goal}", [name]))
                continue
            out.extend(_retrieve_done(tr, name, cmd.object, start, t, late.get((name, t), 0)))
    return out


def _retrieve_done(tr: Transcript, name: str, obj: str, start: int, t: int, late: int) -> list[Finding]:
    held = [k for k in range(start, t + 1) if _holds(tr.frames.get(k), obj, name)]
    if not held:
        return [Finding("tasks", t, f"{name} reported retrieving {obj} without ever holding it", [name])]
    within = RELEASE_WITHIN + late
    later = [_holds(tr.frames.get(k), obj, name) for k in range(t, t + within + 1) if k in tr.frames]
    if len(later) == within + 1 and all(later):  # (a run that ended there: unknown)
        return [Finding("tasks", t, f"{name} reported retrieving {obj} but still holds it", [name])]
    return []


def _holds(f: WorldFrame | None, obj: str, name: str) -> bool:
    """Whether `name` holds `obj` in frame f (alone, or as one of several under the paper's rule)."""
    return f is not None and any(b.name == name and b.holding == obj for b in f.bodies)


def check_sensing(tr: Transcript) -> list[Finding]:
    """sensing: a creature touching an obstacle that was within its ring's range a tick before had a reading."""
    out: list[Finding] = []
    ring = {c.name: c.range_factor * c.radius for c in tr.scenario.creatures if c.kind != "wanderer"}
    reported: set[tuple[str, str]] = set()
    # A reading the world's robot faults dropped (a sonar miss) was not there to have.
    missed = {(e.creature, e.tick) for f in tr.frames.values() for e in f.events if e.reason == "sonar_miss"}
    for t in sorted(tr.frames):
        before, now = tr.frames.get(t - 1), tr.frames[t]
        if before is None:
            continue
        poses_before = {p.name: p for p in before.objects}
        for b in now.bodies:
            reach = ring.get(b.name, 0.0)
            o_seen = tr.obs.get((b.name, t))
            if reach <= 0 or not b.alive or o_seen is None or o_seen.proximity is not None or (b.name, t) in missed:
                continue
            prev = _pose(before, b.name)
            for p in now.objects:
                if p.name == b.holding:
                    continue
                # No point of an object is farther out than its circumscribing circle: a body that far off does
                # not touch it, and most are (the exact distance to a polygon costs 20 times this).
                if math.hypot(b.x - p.x, b.y - p.y) - circumradius(p.shape, p.size) > b.radius + ROUNDING + SLACK:
                    continue
                if distance_to_object(b.x, b.y, object_of(p)) > b.radius + ROUNDING:
                    continue  # not touching
                pb = poses_before.get(p.name)
                if prev is None or pb is None or _holds(before, p.name, b.name):
                    continue  # new, or its own tow a tick before (the ring is mounted to ignore the tow)
                if distance_to_object(*prev, object_of(pb)) > reach - ROUNDING:
                    continue  # out of the ring's range a tick before: nothing to have sensed
                if (b.name, p.name) not in reported:
                    reported.add((b.name, p.name))
                    out.append(
                        Finding(
                            "sensing",
                            t,
                            f"{b.name} touched {p.name}, within its ring's range at tick {t - 1}, with nothing sensed",
                            [b.name],
                        )
                    )
    return out
