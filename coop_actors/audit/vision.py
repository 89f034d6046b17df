"""The vision checker: every vision answer agrees with the world at its tick, occlusion by creatures included.

It rebuilds the world from the frame before the tick and recomputes each sight line with shapely, so a
sensing bug cannot hide behind the code it would check. Frames hold whole units, hence ROUNDING.
"""

from __future__ import annotations

import math

import shapely

from coop_actors.audit.robot import ROUNDING, faults_told
from coop_actors.audit.transcript import Transcript
from protocol.messages import Event, Observation, VisionResult, WorldFrame
from protocol.summary import Finding
from world_service.geometry import distance_to_object, vertices
from world_service.state import Body, Obj, WorldState

__all__ = ["check_vision"]


def _state_of(tr: Transcript, before: WorldFrame, o: Observation, name: str) -> WorldState:
    """The world as the creature's sensors met it: the frame before the tick, its motion flag from its observation."""
    specs = {c.name: c for c in tr.scenario.creatures}
    bodies = []
    for p in before.bodies:
        c = specs.get(p.name)
        if c is None:
            continue
        bodies.append(
            Body(
                p.name,
                c.kind,
                float(c.radius),
                float(p.x),
                float(p.y),
                float(p.heading),
                0.0,
                float(c.range_factor),
                float(c.arm_length),
                float(c.vision_range),
                p.arm_extended,
                float(p.arm_direction),
                p.holding,
                moved=o.moved if p.name == name else False,
                alive=p.alive,
            )
        )
    objects = tuple(
        Obj(p.name, p.shape, float(p.size), float(p.x), float(p.y), float(p.heading), p.held_by)  # type: ignore[arg-type]
        for p in before.objects
    )
    return WorldState(tick=before.tick, radius=float(before.radius), bodies=tuple(bodies), objects=objects)


def _sight_lines(me: Body, target: Obj) -> list[shapely.LineString]:
    """The sight lines to the target's centre and to both edges of its inner circle across the line of sight."""
    half = target.size / 2.0 if target.shape == "triangle" else target.size  # the inner circle's radius
    d = math.hypot(target.x - me.x, target.y - me.y) or 1.0
    nx, ny = -(target.y - me.y) / d * half, (target.x - me.x) / d * half
    ends = [(target.x, target.y), (target.x + nx, target.y + ny), (target.x - nx, target.y - ny)]
    return [shapely.LineString([(me.x, me.y), end]) for end in ends]


def _sight_depth(state: WorldState, me: Body, target: Obj) -> tuple[float, str]:
    """How deep the sight to target cuts into what hides it: an object on the centre line, or creatures on all three.

    Depth, not chord: a line that grazes a cylinder has a long chord for a tiny cut, so whole-unit
    rounding of the poses would swing the chord by several units where the depth moves by one.
    """
    lines = _sight_lines(me, target)
    others = [b for b in state.bodies if b.alive and b.name != me.name]
    # A creature hides the target only if every sight line cuts one: the least cut line says how deep.
    best = min(
        max(((max(0.0, b.radius - line.distance(shapely.Point(b.x, b.y))), b.name) for b in others), default=(0.0, ""))
        for line in lines
    )
    line = lines[0]
    for o in state.objects:
        if o.name == target.name:
            continue
        if o.shape == "cylinder":
            depth = max(0.0, o.size - line.distance(shapely.Point(o.x, o.y)))
        else:
            geom = shapely.Polygon(vertices(o.shape, o.size, o.x, o.y, o.heading))
            piece = line.intersection(geom)
            if piece.is_empty or piece.length == 0.0:
                continue
            # The distance to the outline is concave inside a convex shape: samples along the piece find its top.
            points = [piece.interpolate(i / 16, normalized=True) for i in range(17)]
            depth = max(geom.exterior.distance(p) for p in points)
        best = max(best, (depth, o.name))
    return best


def _vision_finding(state: WorldState, name: str, v: VisionResult, errs: dict[str, Event], exclude: str | None) -> str:
    me = next(b for b in state.bodies if b.name == name)
    if "vision_fail" in errs:
        return "" if not v.found and v.reason == "scan_failed" else "a failed scan answered"
    if v.reason in ("moving", "no_vision", "not_found", "unknown_request", "scan_failed", "misrecognized"):
        if v.reason == "scan_failed" or (v.reason == "misrecognized" and "vision_misread" not in errs):
            return f"answered {v.reason} with no such fault"
        return ""
    # A misread answer names another object than the one seen: the sight and the place are the seen one's.
    seen = errs["vision_misread"].object if "vision_misread" in errs else v.object
    target = next((o for o in state.objects if o.name == seen), None) if seen else None
    if target is not None:
        return _against(state, me, target, v, errs)
    if v.request != "identify":
        return ""
    # The object nearest the point asked, as the world found it; frames round every pose, so any object
    # within rounding of the nearest may have been the one (a near tie is decided by the unrounded world).
    near = [(distance_to_object(v.x, v.y, o), o) for o in state.objects if o.name != exclude]
    if not near:
        return ""
    best = min(d for d, _ in near)
    tied = [o for d, o in sorted(near, key=lambda x: x[0]) if d <= best + 2 * ROUNDING]
    found = [_against(state, me, o, v, errs) for o in tied]
    return "" if "" in found else found[0]


def _against(state: WorldState, me: Body, target: Obj, v: VisionResult, errs: dict[str, Event]) -> str:
    """What is wrong with a vision answer about target ('' when nothing)."""
    dist = math.hypot(target.x - me.x, target.y - me.y)
    if v.reason == "out_of_range":
        return "" if dist >= me.vision_range - 2 * ROUNDING else f"{target.name} called out of range at {dist:.0f}"
    depth, blocker = _sight_depth(state, me, target)
    if v.reason == "obstructed":
        return (
            ""
            if depth > 0.0 or _grazes(state, me, target, v.obstructed_by)
            else f"{target.name} called obstructed with a clear line"
        )
    if not v.found:
        return ""
    if dist > me.vision_range + 2 * ROUNDING:
        return f"{target.name} seen at {dist:.0f}, beyond vision range {me.vision_range:g}"
    if depth > 2 * ROUNDING:
        return f"{target.name} seen through {blocker} (the line cuts {depth:.1f} into it)"
    err = errs.get("vision_range")
    slack = 2 * ROUNDING + (abs(err.x or 0) + 1 if err is not None else 0)
    if "vision_misread" not in errs and math.hypot(v.x - target.x, v.y - target.y) > slack:
        return f"{target.name} placed at ({v.x}, {v.y}), {math.hypot(v.x - target.x, v.y - target.y):.0f} from it"
    if v.request == "locate" and "vision_misread" not in errs and v.object != target.name:
        return f"answered {v.object} for {target.name}"
    return ""


def _grazes(state: WorldState, me: Body, target: Obj, names: list[str]) -> bool:
    lines = _sight_lines(me, target)
    named = [b for b in state.bodies if b.name in names and b.alive]
    if named and all(
        any(ln.distance(shapely.Point(b.x, b.y)) <= b.radius + 2 * ROUNDING for b in named) for ln in lines
    ):
        return True
    line = lines[0]
    for o in state.objects:
        if o.name in names:
            geom = (
                shapely.Point(o.x, o.y).buffer(o.size, 32)
                if o.shape == "cylinder"
                else shapely.Polygon(vertices(o.shape, o.size, o.x, o.y, o.heading))
            )
            if line.distance(geom) <= 2 * ROUNDING:
                return True
    return False


def check_vision(tr: Transcript) -> list[Finding]:
    """vision: every vision answer agrees with the world at its tick, occlusion included, within the injected error."""
    out: list[Finding] = []
    told = faults_told(tr)
    moved_at = {ev.tick for f in tr.frames.values() for ev in f.events if ev.kind == "intervention"}
    for (name, t), o in sorted(tr.obs.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        before = tr.frames.get(t - 1)
        if not o.vision or before is None or t in moved_at:
            continue  # tick 1 has no frame before it; an operator's move lands between the frame and the sight
        state = _state_of(tr, before, o, name)
        if not any(b.name == name for b in state.bodies):
            continue
        for i, v in enumerate(o.vision):
            errs = {
                e.reason or "": e
                for e in told.get((name, t), [])
                if (e.hops or 0) == i and (e.reason or "").startswith("vision")
            }
            asked = tr.acts.get(t - 1, {}).get(name)
            req = asked.sense[i] if asked is not None and i < len(asked.sense) else None
            why = _vision_finding(state, name, v, errs, req.exclude if req is not None else None)
            if why:
                out.append(Finding("vision", t, f"{name}'s {v.request} at {t}: {why}", [name]))
    return out
