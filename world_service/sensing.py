"""The sensors: the proximity ring (`:sense-from`) and vision (`:locate`, `:identify-object-at`), vectorised."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from protocol.messages import Command, Observation, Ping, SenseRequest, VisionResult
from protocol.wire import to_degrees, to_int16
from world_service.arrays import (
    BodyArrays,
    Floats,
    IdentityCache,
    ObjectArrays,
    body_arrays,
    object_arrays,
)
from world_service.geometry import (
    distance_to_object,
    inner_radius,
    near_pairs,
)
from world_service.state import Body, WorldState, body, find_obj, holders
from world_service.tow_ring import tow_proximity

__all__ = ["IDENTIFY_MIN_RADIUS", "identify_at", "locate", "observe", "proximity"]

IDENTIFY_MIN_RADIUS = 60.0
"""`:identify-object-at` looks this far from the point at least (or 3 cc-radii of the largest object)."""

_RAYS = np.radians(np.arange(360, dtype=np.float64))
_UX = np.cos(_RAYS)[:, None]
_UY = np.sin(_RAYS)[:, None]


def _clearances(state: WorldState) -> dict[str, float]:
    """Per alive body, the gap to the nearest other body, object circumcircle or the rim, in one pass.

    A ring whose reach is below its gap sees nothing, so proximity() returns at once instead of
    searching bodies, objects and the rim for that ring alone: one vectorised pass for every body
    is cheaper than those per-ring numpy calls (13-15 % of an in-process tick at 5 and 20 wanderers).
    """
    bs, objs = body_arrays(state.bodies), object_arrays(state.objects)
    n = len(bs.r)
    if n == 0:
        return {}
    gap = state.radius - np.hypot(bs.xy[:, 0], bs.xy[:, 1])
    if n > 1:
        # Only a body within some ring's reach of another's rim can decide a ring: the index finds those pairs.
        ii, jj = near_pairs(bs.xy, float(bs.reach.max() + bs.r.max()))
        d = np.hypot(bs.xy[ii, 0] - bs.xy[jj, 0], bs.xy[ii, 1] - bs.xy[jj, 1])
        np.minimum.at(gap, ii, d - bs.r[jj])
        np.minimum.at(gap, jj, d - bs.r[ii])
    if len(objs.cc):
        d = np.hypot(bs.xy[:, None, 0] - objs.xy[None, :, 0], bs.xy[:, None, 1] - objs.xy[None, :, 1])
        gap = np.minimum(gap, (d - objs.cc[None, :]).min(axis=1))
    values = gap.tolist()
    return {name: values[i] for name, i in bs.index.items()}


_clearance: IdentityCache[WorldState, dict[str, float]] = IdentityCache(_clearances, size=2)


def _ray_circles(px: float, py: float, cx: Floats, cy: Floats, rho: Floats) -> Floats:
    """Distance along each of the 360 rays to the first of the circles (inf if none)."""
    ox, oy = cx - px, cy - py
    proj = _UX * ox + _UY * oy
    disc = proj * proj - (ox * ox + oy * oy - rho * rho)
    root = np.sqrt(np.maximum(disc, 0.0))
    near, far = proj - root, proj + root
    t = np.where(near >= 0.0, near, far)
    t = np.where((disc >= 0.0) & (t >= 0.0), t, np.inf)
    out: Floats = t.min(axis=1)
    return out


def _ray_segments(px: float, py: float, a: Floats, b: Floats) -> Floats:
    """Distance along each of the 360 rays to the first of the segments a->b (inf if none)."""
    ex, ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    wx, wy = a[:, 0] - px, a[:, 1] - py
    denom = _UX * ey - _UY * ex
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        t = (wx * ey - wy * ex) / denom
        s = (wx * _UY - wy * _UX) / denom
    hit = (np.abs(denom) > 1e-12) & (t >= 0.0) & (s >= 0.0) & (s <= 1.0)
    out: Floats = np.where(hit, t, np.inf).min(axis=1)
    return out


def _ray_boundary(px: float, py: float, radius: float) -> Floats:
    """Distance along each ray to the work-area circle, seen from inside it."""
    proj = _UX[:, 0] * px + _UY[:, 0] * py
    disc = proj * proj - (px * px + py * py - radius * radius)
    out: Floats = -proj + np.sqrt(np.maximum(disc, 0.0))
    return out


def proximity(state: WorldState, name: str) -> Ping | None:
    """The ring's nearest obstruction within range_factor * radius of the body centre, or None."""
    me = body(state, name)
    reach = me.range_factor * me.radius
    if reach <= 0.0 or not me.alive or _clearance(state)[name] > reach:
        return None
    px, py = me.x, me.y
    bs, objs = body_arrays(state.bodies), object_arrays(state.objects)
    others = np.nonzero(np.hypot(bs.xy[:, 0] - px, bs.xy[:, 1] - py) - bs.r <= reach)[0]
    others = others[others != bs.index[name]]
    near = objs.near(px, py, reach)
    if me.holding is not None and me.holding in objs.index:
        # The ring is mounted to ignore whatever the arm tows.
        near = near[near != objs.index[me.holding]]
    cyl = near[objs.cylinder[near]]
    hits: list[Floats] = []
    if len(others) or len(cyl):
        cx = np.concatenate((bs.xy[others, 0], objs.xy[cyl, 0]))
        cy = np.concatenate((bs.xy[others, 1], objs.xy[cyl, 1]))
        hits.append(_ray_circles(px, py, cx, cy, np.concatenate((bs.r[others], objs.size[cyl]))))
    if len(cyl) < len(near):
        edges = objs.edges_of(near[~objs.cylinder[near]])
        hits.append(_ray_segments(px, py, objs.ea[edges], objs.eb[edges]))
    if math.hypot(px, py) + reach >= state.radius:
        hits.append(_ray_boundary(px, py, state.radius))
    if not hits:
        return None
    best = hits[0] if len(hits) == 1 else np.minimum.reduce(hits)
    k = int(np.argmin(best))
    if best[k] > reach:
        return None
    return Ping(angle=k, distance=min(65535, max(0, round(float(best[k])))))


def _circle_hits(
    px: float, py: float, dx: float, dy: float, cx: Floats, cy: Floats, r: Floats
) -> list[tuple[int, float]]:
    """(index, distance along p->p+d where the segment enters) of each circle the segment crosses."""
    length = math.hypot(dx, dy)
    ox, oy = cx - px, cy - py
    # Parameter of the closest point on the segment to each centre, clamped to the segment.
    u = np.clip((ox * dx + oy * dy) / max(length * length, 1e-12), 0.0, 1.0)
    gap = np.hypot(ox - u * dx, oy - u * dy)
    out = []
    for i in np.nonzero(gap < r)[0].tolist():
        along = float(ox[i] * dx + oy[i] * dy) / length
        perp2 = float(ox[i] * ox[i] + oy[i] * oy[i]) - along * along
        out.append((i, max(0.0, along - math.sqrt(max(0.0, float(r[i]) ** 2 - perp2)))))
    return out


def _sight_blockers(
    objs: ObjectArrays,
    bs: BodyArrays,
    me: str,
    px: float,
    py: float,
    qx: float,
    qy: float,
    target: int,
    half: float = 0.0,
) -> list[str]:
    """Names of what hides the object centred at q from p, nearest first: objects other than `target`, bodies but mine.

    An object hides it when it cuts the sight line to its centre (the paper's "obstructing object"). A creature
    is a body in the work area, mostly smaller than what it stands before: it hides the object only when it
    (or creatures with it) also cuts both sight lines to the edges of the object's inner circle, `half` either
    side of the centre across the line of sight. A robot in front of a block leaves its sides in view.
    """
    length = math.hypot(qx - px, qy - py)
    if length == 0.0:
        return []
    dx, dy = qx - px, qy - py
    hits: list[tuple[float, str]] = []
    others = [i for n, i in bs.index.items() if n != me]
    if others:
        names = list(bs.index)
        idx = np.array(others)
        cx, cy, r = bs.xy[idx, 0], bs.xy[idx, 1], bs.r[idx]
        centre = _circle_hits(px, py, dx, dy, cx, cy, r)
        nx, ny = -dy / length * half, dx / length * half
        sides = [_circle_hits(px, py, dx + sx, dy + sy, cx, cy, r) for sx, sy in ((nx, ny), (-nx, -ny))]
        if centre and (half <= 0.0 or all(sides)):
            entries: dict[str, float] = {}  # every creature that hides a part, at its nearest entry
            for i, entry in [*centre, *(hit for side in sides if half > 0.0 for hit in side)]:
                n = names[int(idx[i])]
                entries[n] = min(entries.get(n, math.inf), entry)
            hits.extend((entry, n) for n, entry in entries.items())
    mid_x, mid_y = (px + qx) / 2, (py + qy) / 2
    near = objs.near(mid_x, mid_y, length / 2)
    near = near[near != target]
    if not len(near):
        return [n for _, n in sorted(hits)]
    cyl = near[objs.cylinder[near]]
    if len(cyl):
        for i, entry in _circle_hits(px, py, dx, dy, objs.xy[cyl, 0], objs.xy[cyl, 1], objs.size[cyl]):
            hits.append((entry, objs.objects[int(cyl[i])].name))
    polys = near[~objs.cylinder[near]]
    if len(polys):
        edges = objs.edges_of(polys)
        a, b = objs.ea[edges], objs.eb[edges]
        ex, ey = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
        wx, wy = a[:, 0] - px, a[:, 1] - py
        denom = dx * ey - dy * ex
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            t = (wx * ey - wy * ex) / denom
            s = (wx * dy - wy * dx) / denom
        ok = (np.abs(denom) > 1e-12) & (t >= 0.0) & (t <= 1.0) & (s >= 0.0) & (s <= 1.0)
        first: dict[int, float] = {}
        owner = [j for j in polys.tolist() for _ in objs.edges[j]]
        for e in np.nonzero(ok)[0].tolist():
            j = owner[e]
            first[j] = min(first.get(j, math.inf), float(t[e]) * length)
        for j, entry in first.items():
            hits.append((entry, objs.objects[j].name))
    hits.sort()
    return [n for _, n in hits]


def _blind(me: Body, request: str, sought: str | None) -> VisionResult | None:
    if me.vision_range <= 0.0 or not me.alive:
        return VisionResult(request=request, found=False, object=sought, reason="no_vision")
    if me.moved:
        return VisionResult(request=request, found=False, object=sought, reason="moving")
    return None


def locate(state: WorldState, name: str, sought: str) -> VisionResult:
    """The paper's `:locate`: the sought object's name and centre if it is in range and in sight."""
    me = body(state, name)
    refused = _blind(me, "locate", sought)
    if refused is not None:
        return refused
    target = find_obj(state, sought)
    if target is None:
        return VisionResult(request="locate", found=False, object=sought, reason="not_found")
    if math.hypot(target.x - me.x, target.y - me.y) > me.vision_range:
        return VisionResult(request="locate", found=False, object=sought, reason="out_of_range")
    # The clockwise scan recognises each object in range whose centre is in sight; under that rule the
    # sought object is found exactly when its own sight line is clear, so only that line is traced.
    objs = object_arrays(state.objects)
    bs, j = body_arrays(state.bodies), objs.index[sought]
    blockers = _sight_blockers(objs, bs, name, me.x, me.y, target.x, target.y, j, inner_radius(target))
    if blockers:
        return VisionResult(request="locate", found=False, object=sought, reason="obstructed", obstructed_by=blockers)
    held = bool(holders(target))
    return VisionResult(
        request="locate", found=True, object=sought, x=to_int16(target.x), y=to_int16(target.y), held=held
    )


def identify_at(state: WorldState, name: str, x: float, y: float, exclude: str | None = None) -> VisionResult:
    """The paper's `:identify-object-at`: the object nearest (x, y), if it is in range and in sight."""
    me = body(state, name)
    qx, qy = to_int16(x), to_int16(y)
    refused = _blind(me, "identify", None)
    if refused is not None:
        return VisionResult(request="identify", found=False, x=qx, y=qy, reason=refused.reason)
    objs = object_arrays(state.objects)
    search = max(3.0 * objs.max_cc, IDENTIFY_MIN_RADIUS)
    best: tuple[float, int] | None = None
    for j in objs.near(x, y, search).tolist():
        if objs.objects[j].name == exclude:
            continue  # the asker knows this one is not it (the helped creature's own tow)
        d = distance_to_object(x, y, objs.objects[j])
        if d <= search and (best is None or (d, j) < best):
            best = (d, j)
    if best is None:
        return VisionResult(request="identify", found=False, x=qx, y=qy, reason="not_found")
    o = objs.objects[best[1]]
    if math.hypot(o.x - me.x, o.y - me.y) > me.vision_range:
        return VisionResult(request="identify", found=False, x=qx, y=qy, reason="out_of_range")
    blockers = _sight_blockers(objs, body_arrays(state.bodies), name, me.x, me.y, o.x, o.y, best[1], inner_radius(o))
    if blockers:
        return VisionResult(request="identify", found=False, x=qx, y=qy, reason="obstructed", obstructed_by=blockers)
    return VisionResult(
        request="identify", found=True, object=o.name, x=to_int16(o.x), y=to_int16(o.y), held=bool(holders(o))
    )


def _answer(state: WorldState, name: str, req: SenseRequest) -> VisionResult:
    if req.request == "locate":
        if req.object is None:
            return VisionResult(request="locate", found=False, reason="not_found")
        return locate(state, name, req.object)
    if req.request == "identify":
        return identify_at(state, name, req.x, req.y, req.exclude)
    return VisionResult(request=req.request, found=False, reason="unknown_request")


def observe(
    state: WorldState,
    name: str,
    sense: Sequence[SenseRequest] = (),
    *,
    run: str = "",
    tick: int = 0,
    commands: Sequence[Command] = (),
) -> Observation:
    """One creature's observation of tick `tick`: odometry, arm, ring, the answers to its vision requests."""
    me = body(state, name)
    ring = proximity(state, name) if me.range_factor > 0.0 else None  # every creature has its ring
    return Observation(
        run=run,
        sender="world",
        inc=0,
        seq=tick,
        tick=tick,
        x=to_int16(me.x),
        y=to_int16(me.y),
        heading=to_degrees(me.heading),
        speed=to_int16(me.speed),
        moved=me.moved,
        arm_extended=me.arm_extended,
        arm_direction=to_degrees(me.arm_direction),
        holding=me.holding,
        proximity=ring,
        vision=[_answer(state, name, req) for req in sense],
        commands=list(commands),
        tow_proximity=tow_proximity(state, name) if me.holding is not None and me.kind != "beacon" else None,
    )
