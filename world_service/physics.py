"""One world tick: arms, then moves computed from the old state and applied together, then encounters."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping

import numpy as np
from msgspec import structs

from protocol.messages import Act, Event
from protocol.wire import to_int16
from world_service.encounters import meetings
from world_service.geometry import (
    EPS,
    SCALAR_BODIES,
    Footprint,
    area_excess,
    body_footprint,
    gap_to_object,
    hypot_np,
    near_pairs,
    object_footprint,
    penetration,
    translated,
)
from world_service.state import Body, Obj, WorldState, holders, let_go

__all__ = ["GRASP_SLACK", "step"]

GRASP_SLACK = 1e-6
"""Reach tolerance added to arm_length so that a creature stopped exactly at arm's length can grasp."""

_KIND_ORDER = {"released": 0, "grasped": 1, "grasp_refused": 2, "encounter": 3}
_BISECTIONS = 10


class _Unit:
    """Bodies that move as one (a body, or every holder of one object) and what they tow.

    Each member keeps its own heading; the unit's planned displacement is the net pull of its
    members (their mean), and the granted one is what the world allows of it.
    """

    __slots__ = ("body", "dx", "dy", "gx", "gy", "headings", "members", "parts", "reach", "towed")

    def __init__(self, members: list[tuple[Body, float, float, float]], towed: Obj | None) -> None:
        self.body = members[0][0]
        self.members = tuple(m[0] for m in members)
        self.headings = tuple(m[1] for m in members)
        self.dx = sum(m[2] for m in members) / len(members)
        self.dy = sum(m[3] for m in members) / len(members)
        self.parts: tuple[Footprint, ...] = tuple(body_footprint(b) for b in self.members)
        self.towed = towed.name if towed is not None else None
        if towed is not None:
            self.parts += (object_footprint(towed),)
        # A bounding disc about the first body's centre that covers every part, for the broad phase.
        bx, by = self.body.x, self.body.y
        self.reach = max(math.hypot(p.x - bx, p.y - by) + p.r for p in self.parts)
        self.gx, self.gy = 0.0, 0.0


def _worse(new: float, old: float) -> bool:
    # A pair that already overlapped (a bad scenario or a revived body) may stay or separate, never go deeper.
    return new > EPS and new > old + EPS


def _event_key(e: Event) -> tuple[int, str, str]:
    return _KIND_ORDER.get(e.kind, 99), e.creature, e.object or e.other or ""


def _arms(
    state: WorldState, bodies: dict[str, Body], objects: dict[str, Obj], actions: Mapping[str, Act], tick: int
) -> list[Event]:
    events: list[Event] = []
    grasps: list[tuple[str, str]] = []
    paper = state.grasp == "paper"
    for b in state.bodies:
        act = actions.get(b.name)
        if not b.alive or act is None or act.arm is None:
            continue
        arm = act.arm
        holding = b.holding
        if holding is not None and (arm.release or not arm.extend):
            o = objects.get(holding)
            if o is not None and b.name in holders(o):
                objects[holding] = let_go(o, b.name)
                events.append(
                    Event(tick=tick, kind="released", creature=b.name, object=holding, x=to_int16(o.x), y=to_int16(o.y))
                )
            holding = None
        direction = b.arm_direction if arm.direction is None else float(arm.direction % 360)
        bodies[b.name] = structs.replace(b, arm_extended=arm.extend, arm_direction=direction, holding=holding)
        if arm.grasp is not None:
            grasps.append((b.name, arm.grasp))

    contenders: dict[str, list[tuple[float, str]]] = {}
    for name, target in grasps:
        b = bodies[name]
        o = objects.get(target)
        if o is not None and b.holding == target:
            continue  # grasping what it already holds is a no-op, so a plan may repeat the command
        if o is None:
            reason = "no_such_object"
        elif not b.arm_extended:
            reason = "arm_retracted"
        elif b.holding is not None:
            reason = "already_holding"
        elif o.held_by is not None and not paper:
            reason = "usurped"
        else:
            gap = gap_to_object(b.x, b.y, b.radius, o)
            if gap <= b.arm_length + GRASP_SLACK:
                contenders.setdefault(target, []).append((gap, name))
                continue
            reason = "out_of_reach"
        events.append(Event(tick=tick, kind="grasp_refused", creature=name, object=target, reason=reason))

    for target, ranked in contenders.items():
        ranked.sort()  # nearest first, ties by name
        # Exclusive: the nearest grasper wins and the others are refused. Paper: every arm in reach latches on.
        winners = [n for _, n in ranked] if paper else [ranked[0][1]]
        o = objects[target]
        held = holders(o) + tuple(winners)
        objects[target] = structs.replace(o, held_by=held[0], co_holders=held[1:])
        for winner in winners:
            bodies[winner] = structs.replace(bodies[winner], holding=target)
            events.append(
                Event(tick=tick, kind="grasped", creature=winner, object=target, x=to_int16(o.x), y=to_int16(o.y))
            )
        for _, loser in ranked[len(winners) :]:
            events.append(Event(tick=tick, kind="grasp_refused", creature=loser, object=target, reason="usurped"))
    return events


def _inner(fp: Footprint) -> float:
    # Triangles have the smallest inscribed circle: half their circumradius.
    return fp.r / 2 if fp.verts else fp.r


def _area_limit(fp: Footprint, ux: float, uy: float, radius: float) -> float:
    """How far a footprint can travel along the unit vector u before it pokes out of the area."""
    points = [(fp.x, fp.y, radius - fp.r)] if not fp.verts else [(vx, vy, radius) for vx, vy in fp.verts]
    best = math.inf
    for qx, qy, lim in points:
        proj = qx * ux + qy * uy
        disc = proj * proj - (qx * qx + qy * qy - lim * lim)
        if disc < 0.0 or qx * qx + qy * qy > lim * lim:
            return math.inf  # already outside (a bad start): leave it to the tolerant check
        best = min(best, -proj + math.sqrt(disc))
    return max(0.0, best)


def _largest_fraction(unit: _Unit, statics: list[Footprint], radius: float) -> float:
    length = math.hypot(unit.dx, unit.dy)
    ux, uy = unit.dx / length, unit.dy / length
    stop = min(1.0, *(_area_limit(p, ux, uy, radius) / length for p in unit.parts))
    samples = {stop}
    pairs: list[tuple[Footprint, Footprint, float]] = []
    for p in unit.parts:
        for s in statics:
            # The stretch of the path where the two circumscribing circles overlap is the only place
            # they can touch; sample it densely enough that the move cannot skip over the obstacle.
            ox, oy = s.x - p.x, s.y - p.y
            reach = p.r + s.r
            proj = ox * ux + oy * uy
            disc = reach * reach - (ox * ox + oy * oy - proj * proj)
            if disc <= 0.0:
                continue
            root = math.sqrt(disc)
            t, t_out = max(0.0, proj - root), min(length * stop, proj + root)
            if t_out <= 0.0 or t >= length * stop:
                continue
            pairs.append((p, s, penetration(p, s)))
            spacing = max(0.25, _inner(p) + _inner(s))
            while t < t_out:
                samples.add(t / length)
                t += spacing
            samples.add(t_out / length)
    areas = [(p, area_excess(p, radius)) for p in unit.parts]

    def ok(f: float) -> bool:
        dx, dy = f * unit.dx, f * unit.dy
        for p, s, old in pairs:
            if _worse(penetration(translated(p, dx, dy), s), old):
                return False
        return all(not _worse(area_excess(translated(p, dx, dy), radius), old) for p, old in areas)

    return _bisect(ok, sorted(samples))


def _bisect(ok: Callable[[float], bool], samples: list[float]) -> float:
    """The last sample that is ok, refined by bisection towards the first that is not."""
    lo = 0.0
    for f in samples:
        if f <= 0.0:
            continue
        if not ok(f):
            hi = f
            break
        lo = f
    else:
        return lo
    for _ in range(_BISECTIONS):
        mid = (lo + hi) / 2
        if ok(mid):
            lo = mid
        else:
            hi = mid
    return lo


def _conflict(a: _Unit, b: _Unit) -> bool:
    for pa in a.parts:
        for pb in b.parts:
            new = penetration(translated(pa, a.gx, a.gy), translated(pb, b.gx, b.gy))
            # The old depth is only needed (and only computed) when the new positions overlap.
            if new > EPS and _worse(new, penetration(pa, pb)):
                return True
    return False


def _resolve_pairs(units: list[_Unit]) -> None:
    n = len(units)
    if n < 2:
        return
    if n <= SCALAR_BODIES:
        _resolve_pairs_scalar(units)
        return
    old = np.array([(u.body.x, u.body.y) for u in units])
    disp = np.array([(u.gx, u.gy) for u in units])
    moving = (disp != 0.0).any(axis=1)
    reach = np.array([u.reach for u in units])
    # Displacements only ever shrink (to zero) below, so pairs further apart than this never come close.
    ii, jj = near_pairs(old, 2.0 * float((reach + np.hypot(disp[:, 0], disp[:, 1])).max()))
    limit = (reach[ii] + reach[jj]) ** 2
    while moving.any():
        pos = old + disp
        gap = pos[ii] - pos[jj]
        close = np.nonzero(((gap * gap).sum(axis=1) < limit) & (moving[ii] | moving[jj]))[0]
        revert: set[int] = set()
        for i, j in zip(ii[close].tolist(), jj[close].tolist(), strict=True):
            if _conflict(units[i], units[j]):
                revert.update(k for k in (i, j) if moving[k])
        if not revert:
            return
        # Old positions are always consistent with each other, so reverting both sides converges.
        for k in revert:
            units[k].gx = units[k].gy = 0.0
            disp[k] = 0.0
            moving[k] = False


def _resolve_pairs_scalar(units: list[_Unit]) -> None:
    """_resolve_pairs with plain arithmetic, the same operations in the same order (so the same bits)."""
    n = len(units)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    moving = [u.gx != 0.0 or u.gy != 0.0 for u in units]
    while any(moving):
        pos = [(u.body.x + u.gx, u.body.y + u.gy) for u in units]
        revert: set[int] = set()
        for i, j in pairs:
            if not (moving[i] or moving[j]):
                continue
            gx, gy = pos[i][0] - pos[j][0], pos[i][1] - pos[j][1]
            reach = units[i].reach + units[j].reach  # numpy squares by multiplying, as here
            if gx * gx + gy * gy < reach * reach and _conflict(units[i], units[j]):
                revert.update(k for k in (i, j) if moving[k])
        if not revert:
            return
        for k in revert:
            units[k].gx = units[k].gy = 0.0
            moving[k] = False


def _plan(
    state: WorldState, bodies: dict[str, Body], objects: dict[str, Obj], actions: Mapping[str, Act]
) -> list[_Unit]:
    units: list[_Unit] = []
    teams: dict[str, list[tuple[Body, float, float, float]]] = {}  # an object held by several: its holders
    for b0 in state.bodies:
        if not b0.alive:
            continue
        b = bodies[b0.name]
        act = actions.get(b.name)
        heading = b.heading if act is None or act.heading is None else float(act.heading % 360)
        speed = 0.0 if act is None else float(max(0, act.speed))
        t = math.radians(heading)
        member = (b, heading, speed * math.cos(t), speed * math.sin(t))
        towed = objects.get(b.holding) if b.holding is not None else None
        if towed is not None and b.name not in holders(towed):
            towed = None
        if towed is not None and towed.co_holders:
            teams.setdefault(towed.name, []).append(member)
            continue
        units.append(_Unit([member], towed))
    for name, team in teams.items():
        units.append(_Unit(team, objects[name]))
    return units


def _move(units: list[_Unit], objects: dict[str, Obj], radius: float) -> None:
    movers = [u for u in units if u.dx != 0.0 or u.dy != 0.0]
    if not movers:
        return
    towed = {u.towed for u in units if u.towed is not None}
    statics = [object_footprint(o) for o in objects.values() if o.name not in towed]
    if len(movers) <= SCALAR_BODIES:
        clear = [_clear_path(u, statics, radius) for u in movers]
    else:
        clear = _clear_paths(movers, statics, radius)
    for u, free in zip(movers, clear, strict=True):
        f = 1.0 if free else _largest_fraction(u, statics, radius)
        u.gx, u.gy = f * u.dx, f * u.dy


def _clear_path(u: _Unit, statics: list[Footprint], radius: float) -> bool:
    """_clear_paths for one mover, with plain arithmetic (the same bits)."""
    b = u.body
    x, y, r, dx, dy = b.x, b.y, b.radius, u.dx, u.dy
    if len(u.parts) != 1 or not hypot_np(x + dx, y + dy) + r <= radius:
        return False
    sweep = r + hypot_np(dx, dy)
    return not any(hypot_np(x - f.x, y - f.y) < f.r + sweep for f in statics)


def _clear_paths(movers: list[_Unit], statics: list[Footprint], radius: float) -> list[bool]:
    """Which movers surely move all the way: the broad phase for all of them at once."""
    m = np.array([(u.body.x, u.body.y, u.body.radius, u.dx, u.dy, len(u.parts)) for u in movers])
    x, y, r, dx, dy = m[:, 0], m[:, 1], m[:, 2], m[:, 3], m[:, 4]
    # Broad phase for all movers at once: a lone disc whose whole path stays clear of every static
    # circumscribing circle and whose end point is inside the (convex) area moves all the way.
    clear = (m[:, 5] == 1) & (np.hypot(x + dx, y + dy) + r <= radius)
    if statics:
        s = np.array([(f.x, f.y, f.r) for f in statics])
        d = np.hypot(x[:, None] - s[None, :, 0], y[:, None] - s[None, :, 1])
        clear &= ~(d < s[None, :, 2] + (r + np.hypot(dx, dy))[:, None]).any(axis=1)
    out: list[bool] = clear.tolist()
    return out


def step(state: WorldState, actions: Mapping[str, Act]) -> tuple[WorldState, list[Event]]:
    """Advance the world one tick under the creatures' acts; return the new state and what happened."""
    tick = state.tick + 1
    bodies = {b.name: b for b in state.bodies}
    objects = {o.name: o for o in state.objects}
    events = _arms(state, bodies, objects, actions, tick)
    units = _plan(state, bodies, objects, actions)
    _move(units, objects, state.radius)
    _resolve_pairs(units)
    for u in units:
        dist = math.hypot(u.gx, u.gy)
        for b, heading in zip(u.members, u.headings, strict=True):
            bodies[b.name] = structs.replace(
                b, x=b.x + u.gx, y=b.y + u.gy, heading=heading, speed=dist, moved=dist > 0.0
            )
        if u.towed is not None and dist > 0.0:
            o = objects[u.towed]
            objects[o.name] = structs.replace(o, x=o.x + u.gx, y=o.y + u.gy)
    for b in state.bodies:
        if not b.alive and (b.speed or b.moved):
            bodies[b.name] = structs.replace(b, speed=0.0, moved=False)
    encounters, met = meetings(state, bodies, tick)
    events.extend(met)
    events.sort(key=_event_key)
    new = WorldState(
        tick=tick,
        radius=state.radius,
        bodies=tuple(bodies[b.name] for b in state.bodies),
        objects=tuple(objects[o.name] for o in state.objects),
        encounters=encounters,
        grasp=state.grasp,
    )
    return new, events
