"""Map-guided navigation: a shortest path around the known obstacles, followed one waypoint at a time.

The planner grows each obstacle the map holds by the creature's radius (and, towing, by half its arm)
and NAV_MARGIN, draws a NAV_SIDES-gon round each grown disc, and runs A* over the polygons' corners,
testing each edge against every grown disc as it is expanded (a visibility graph, built lazily). The
reactive competences stay in charge: :move-to still runs away from what the ring senses and still
finds the creature stuck; navigation only chooses the point it moves towards. A path is planned
again when its next leg crosses something the map learned since, when its goal moves, and every
NAV_REPLAN ticks; with no path known (or no ops to plan), the creature heads straight for its
target, as the paper's co-op does. So does one that planned NAV_GIVE_UP times for one goal without
reaching a waypoint: a map that misleads must not keep :see-if-stalled from ever finding it stuck
(each new waypoint starts its progress history afresh), so it goes the reactive way for a while.
"""

from __future__ import annotations

import heapq
import math

import msgspec
import numpy as np

from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Entry
from coop_actors.behaviours.motion import distance
from coop_actors.behaviours.spacemap import obstacles
from coop_actors.behaviours.tunables import (
    COST_PLAN_NODE,
    COST_PLAN_TESTS,
    NAV_CORRIDOR,
    NAV_GIVE_UP,
    NAV_MARGIN,
    NAV_REPLAN,
    NAV_RETRY,
    NAV_SIDES,
    RETRIEVE_SPEED,
)

__all__ = ["Disc", "blocked", "plan_path", "waypoint"]

Disc = tuple[float, float, float]  # an obstacle grown by the traveller: centre and radius
Point = tuple[int, int]


def blocked(a: tuple[float, float], b: tuple[float, float], discs: list[Disc], slack: float = 0.5) -> bool:
    """Whether the segment a-b enters any disc (deeper than `slack`)."""
    return any(_off_line(a, b, (cx, cy)) < r - slack for cx, cy, r in discs)


def _corners(discs: list[Disc], area: float, radius: float) -> list[tuple[float, float]]:
    """The polygons' corners that stand clear of every disc and inside the work area."""
    grow = 1.0 / math.cos(math.pi / NAV_SIDES)
    out: list[tuple[float, float]] = []
    for cx, cy, r in discs:
        for k in range(NAV_SIDES):
            a = 2 * math.pi * (k + 0.5) / NAV_SIDES
            p = (cx + (r * grow + 0.5) * math.cos(a), cy + (r * grow + 0.5) * math.sin(a))
            if area > 0 and math.hypot(*p) + radius > area:
                continue
            if all(math.hypot(p[0] - ox, p[1] - oy) >= orad for ox, oy, orad in discs):
                out.append(p)
    return out


def plan_path(
    start: Point, goal: Point, discs: list[Disc], area: float = 0.0, radius: float = 0.0
) -> tuple[list[Point] | None, int]:
    """The shortest corner path from start to goal around the discs (None: there is none), and its ops."""
    nodes = [(float(start[0]), float(start[1])), (float(goal[0]), float(goal[1])), *_corners(discs, area, radius)]
    pts = np.array(nodes)
    cs = np.array([(x, y) for x, y, _ in discs]) if discs else np.zeros((0, 2))
    rs = np.array([r for _, _, r in discs]) if discs else np.zeros(0)
    g = {0: 0.0}
    came: dict[int, int] = {}
    done: set[int] = set()
    heap = [(distance(nodes[0], nodes[1]), 0)]
    ops = 0
    while heap:
        _, i = heapq.heappop(heap)
        if i in done:
            continue
        done.add(i)
        ops += COST_PLAN_NODE + max(1, len(nodes) * len(discs) // COST_PLAN_TESTS)
        if i == 1:
            path = [1]
            while path[-1] in came:
                path.append(came[path[-1]])
            return [(round(nodes[k][0]), round(nodes[k][1])) for k in reversed(path[:-1])], ops
        vis = _visible(pts[i], pts, cs, rs)
        for j in map(int, np.nonzero(vis)[0]):
            if j in done:
                continue
            cost = g[i] + distance(nodes[i], nodes[j])
            if cost < g.get(j, math.inf):
                g[j] = cost
                came[j] = i
                heapq.heappush(heap, (cost + distance(nodes[j], nodes[1]), j))
    return None, ops


def _visible(p: np.ndarray, pts: np.ndarray, cs: np.ndarray, rs: np.ndarray) -> np.ndarray:
    """Which points the segment from p reaches without entering a disc (a mask over pts)."""
    if len(rs) == 0:
        return np.ones(len(pts), dtype=bool)
    d = pts - p  # (N, 2)
    ll = np.maximum((d * d).sum(axis=1), 1e-9)  # (N,)
    rel = cs - p  # (M, 2)
    t = np.clip((d @ rel.T) / ll[:, None], 0.0, 1.0)  # (N, M)
    cx = p[0] + t * d[:, 0:1] - cs[:, 0]
    cy = p[1] + t * d[:, 1:2] - cs[:, 1]
    return np.asarray((np.hypot(cx, cy) >= rs - 0.5).all(axis=1))


def _plan(ctx: Ctx, here: Point, target: Point, discs: list[Disc], every: list[Disc]) -> tuple[list[Point] | None, int]:
    """Plan round the corridor's discs; a path that crosses one left out is planned again with it (twice at most)."""
    spent = 0
    for _ in range(3):
        found, ops = plan_path(here, target, discs, ctx.p.area, ctx.p.radius)
        spent += ops
        if found is None:
            return None, spent
        legs = list(zip([here, *found[:-1]], found, strict=True))
        missed = [d for d in every if d not in discs and any(blocked(a, b, [d]) for a, b in legs)]
        if not missed:
            return found, spent
        discs = [*discs, *missed]
    return None, spent


def _discs(ctx: Ctx, start: Point, goal: Point, entries: list[Entry]) -> list[Disc]:
    """The obstacles grown by the traveller, nearest the straight way first, none holding start or goal."""
    grow = ctx.p.radius + NAV_MARGIN + (ctx.p.arm_length / 2 if ctx.obs.holding is not None else 0.0)
    discs: list[tuple[float, Disc]] = []
    for e in entries:
        # One the creature already stands in (or its goal does) shrinks to leave it at the edge: the path then
        # leaves it at a tangent, and the ring and the arm deal with how near it truly is.
        r = min(e.r + grow, distance(start, (e.x, e.y)) - 0.5, distance(goal, (e.x, e.y)) - 0.5)
        if r <= 0:
            continue
        discs.append((_off_line(start, goal, (e.x, e.y)) - r, (float(e.x), float(e.y), r)))
    discs.sort(key=lambda d: d[0])
    return [d for _, d in discs]


def _off_line(a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]) -> float:
    """How far c is from the segment a-b."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0 else max(0.0, min(1.0, ((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / ll))
    return math.hypot(a[0] + t * dx - c[0], a[1] + t * dy - c[1])


def _exclude(ctx: Ctx) -> set[str]:
    """What is no obstacle to this trip: its own target (the arm must reach it) and its tow."""
    out = {n for n in (ctx.obs.holding,) if n is not None}
    task = ctx.mem.task
    if task is not None and task.object is not None and not task.grasped:
        out.add(task.object)
    return out


def waypoint(ctx: Ctx, target: Point) -> Point:
    """Where to head for `target` this tick: the next corner of a path round the known obstacles, or target itself."""
    nav = ctx.mem.nav
    if ctx.p.navigation != "map" or nav is None:
        return target
    here = ctx.xy
    path = [p for p in nav.path if distance(here, p) >= RETRIEVE_SPEED] if nav.goal == target else []
    if nav.goal != target or len(path) < len(nav.path):
        nav = msgspec.structs.replace(nav, replans=0)  # a new goal, or a waypoint reached: progress
        ctx.update(nav=nav)
    if nav.replans >= NAV_GIVE_UP and ctx.now - nav.planned < NAV_REPLAN:
        # Plan after plan for this goal and no waypoint reached: the map misleads it here. The reactive way, whose
        # :see-if-stalled and help requests handle a jam, until a plan is worth trying again.
        return target
    every = _discs(ctx, here, target, obstacles(ctx, _exclude(ctx)))
    discs = every[:NAV_CORRIDOR]  # a plan starts with the corridor's; one it crosses of the rest is added
    legs = list(zip([here, *path], [*path, target], strict=True))
    same = nav.goal == target
    if same and ctx.now - nav.planned < NAV_REPLAN:
        # The plan stands while its legs stay clear; a plan that found no way is not tried again so soon,
        # and one whose legs the map has since blocked is made again at most every NAV_RETRY ticks.
        clear = not any(blocked(a, b, discs) for a, b in legs)
        if clear or (nav.no_path and not path) or ctx.now - nav.planned < NAV_RETRY:
            if path != nav.path:
                ctx.update(nav=msgspec.structs.replace(nav, path=path))
            return path[0] if path else target
    if not discs or not blocked(here, target, discs):
        ctx.update(nav=msgspec.structs.replace(nav, path=[], goal=target, planned=ctx.now, no_path=False))
        return target
    ops = len(discs) * NAV_SIDES * COST_PLAN_NODE  # the least a plan costs: its corners
    if not ctx.affords(ops, ctx.send_reserve):
        return target  # no ops to plan this tick: the reactive way, and a plan on a later tick
    found, spent = _plan(ctx, here, target, discs, every)
    ctx.charge(spent)
    replans = nav.replans + 1 if nav.goal == target else 1
    ctx.update(
        nav=msgspec.structs.replace(
            nav, path=found or [], goal=target, planned=ctx.now, no_path=found is None, replans=replans
        )
    )
    reason = "ok" if found else "no_path"
    ctx.event("path_planned", x=target[0], y=target[1], hops=len(found or []), path=found or [], reason=reason)
    return found[0] if found else target
