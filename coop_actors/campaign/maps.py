"""The paper's future work, measured: the reactive co-op against space maps shared by broadcast.

The model (fixed before any run, the same for both navigations, so they are compared on the same
layouts): a work area of radius 400 with the paper scenario's two diagonal beacons (vision 700) and
its three retrievers (radius 12, 10, 16; arm 40). r1 is sent at tick 1 for a target at least 250
away; r2 and r3 stay idle and answer its help requests. Between r1 and its target stands a wall of
three or four obstacles across the straight way, with gaps of 8 to 30 units between them (some
too narrow for r1 to pass), and 10 to 14 more objects lie at random, at least 10 apart: more
obstacles than the paper's six, narrow gaps, and the target behind obstacles.

Mischief (every other layout): at tick 120 the operator moves the target to a random clear spot,
and drops a new block on the straight way, three quarters of the way from r1's start to the
target's old place, as in the paper's conclusion ("we can move objects ... add obstacles"). The
world refuses a drop onto a creature (it is then logged and the run goes on without it). A map then
holds a stale target and misses an obstacle until its ring, a locate answer or a report says otherwise.

Each layout runs with navigation "reactive" and "map", at every loss rate asked for (and loss 0.2
with the robot faults of ``ROBOT`` when asked). A retrieval succeeds when r1's task is done within
the tick limit.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass
from typing import Any

import msgspec
from msgspec import Struct

from coop_actors.audit.maps import map_staleness
from coop_actors.campaign.beacons import RADIUS, RETRIEVERS, _clear, _point
from protocol.radio import circumradius
from protocol.robot_notation import parse_robot_specs
from protocol.scenario import Scenario, parse_scenario

__all__ = ["LOSSES", "MAX_TICKS", "NAVIGATIONS", "MapLayout", "MapRun", "make_map_layout", "map_scenario", "run_map"]

MAX_TICKS = 1500
LOSSES = (0.0, 0.2, 0.4)
NAVIGATIONS = ("reactive", "map")
BEACONS = ((300.0, 200.0), (-300.0, -200.0))
ARM = 40.0
MISCHIEF_TICK = 120
DROPPED = 18.0  # the dropped block's size
ROBOT = "sonar_miss=0.05,sonar_noise=2,vision_fail=0.1,vision_noise=3,slip=0.1,grasp_fail=0.2,tow_slip=0.02"
SIZES = {"cylinder": (10.0, 20.0), "block": (10.0, 24.0), "triangle": (14.0, 30.0)}


@dataclass(frozen=True, slots=True)
class MapLayout:
    """One seeded layout: objects, the retrievers' starts, r1's target, and the mischief (None: none)."""

    index: int
    objects: list[dict[str, Any]]
    retrievers: list[tuple[float, float, int]]
    target: str
    moved_to: tuple[float, float] | None
    dropped: tuple[float, float] | None


Circle = tuple[float, float, float]


def _wall(rng: random.Random, start: tuple[float, float], goal: tuple[float, float]) -> list[Circle]:
    """Three or four blocks across the straight way, about mid-way, with gaps of 8 to 30 between them."""
    mx, my = (start[0] + goal[0]) / 2, (start[1] + goal[1]) / 2
    along = math.atan2(goal[1] - start[1], goal[0] - start[0])
    across = along + math.pi / 2
    n = rng.choice((3, 4))
    sizes = [round(rng.uniform(12.0, 20.0), 1) for _ in range(n)]
    gaps = [rng.uniform(8.0, 30.0) for _ in range(n - 1)]
    widths = [circumradius("block", s) for s in sizes]
    total = sum(2 * w for w in widths) + sum(gaps)
    pos = -total / 2
    out = []
    for i, (s, w) in enumerate(zip(sizes, widths, strict=True)):
        c = pos + w
        out.append((round(mx + c * math.cos(across), 1), round(my + c * math.sin(across), 1), s))
        pos += 2 * w + (gaps[i] if i < len(gaps) else 0.0)
    return out


def make_map_layout(seed: int, index: int) -> MapLayout:
    """Layout number index of the experiment seeded with seed."""
    rng = random.Random(f"maps:{seed}:{index}")
    taken: list[tuple[float, float, float]] = [(x, y, 6.0) for x, y in BEACONS]
    objects: list[dict[str, Any]] = []
    rad1 = RETRIEVERS[0][1]
    for _ in range(5000):
        sx, sy = _point(rng, RADIUS - rad1 - 30)
        tx, ty = _point(rng, RADIUS - 60)
        if math.hypot(tx - sx, ty - sy) >= 250 and _clear(sx, sy, rad1, taken) and _clear(tx, ty, 20, taken):
            break
    target = "Cylinder1"
    objects.append({"name": target, "shape": "cylinder", "size": 12.0, "x": tx, "y": ty, "heading": 0})
    taken += [(tx, ty, 12.0), (sx, sy, rad1)]
    for k, (wx, wy, s) in enumerate(_wall(rng, (sx, sy), (tx, ty))):
        if math.hypot(wx, wy) + s * 1.5 < RADIUS and all(math.hypot(wx - x, wy - y) >= r + s + 4 for x, y, r in taken):
            objects.append({"name": f"Wall{k + 1}", "shape": "block", "size": s, "x": wx, "y": wy, "heading": 0})
            taken.append((wx, wy, circumradius("block", s)))
    for i in range(rng.randint(10, 14)):
        shape = rng.choice(sorted(SIZES))
        size = round(rng.uniform(*SIZES[shape]), 1)
        cc = circumradius(shape, size)
        for _ in range(500):
            x, y = _point(rng, RADIUS - cc - 10)
            if _clear(x, y, cc, taken):
                objects.append(
                    {
                        "name": f"{shape.capitalize()}{i + 2}",
                        "shape": shape,
                        "size": size,
                        "x": x,
                        "y": y,
                        "heading": rng.randrange(360),
                    }
                )
                taken.append((x, y, cc))
                break
    starts: list[tuple[float, float, int]] = [(sx, sy, rng.randrange(360))]
    for _, radius in RETRIEVERS[1:]:
        for _ in range(5000):
            rx, ry = _point(rng, RADIUS - radius - 10)
            if _clear(rx, ry, radius, taken):
                break
        taken.append((rx, ry, radius))
        starts.append((rx, ry, rng.randrange(360)))
    moved_to = dropped = None
    if index % 2 == 1:
        # The new block lies on the straight way, three quarters of the way to the target (past the wall),
        # nudged along it until clear.
        for k in range(40):
            f = 0.75 + 0.01 * (k if k % 2 == 0 else -k)
            x, y = round(sx + f * (tx - sx), 1), round(sy + f * (ty - sy), 1)
            if _clear(x, y, circumradius("block", DROPPED), taken):
                dropped = (x, y)
                taken.append((x, y, circumradius("block", DROPPED)))
                break
        for _ in range(2000):
            mx, my = _point(rng, RADIUS - 60)
            if _clear(mx, my, 30, taken):
                moved_to = (mx, my)
                break
    return MapLayout(index, objects, starts, target, moved_to, dropped)


def map_scenario(layout: MapLayout, navigation: str, loss: float, robot: bool, max_ticks: int = MAX_TICKS) -> Scenario:
    """The validated scenario of one layout, one navigation and one fault level."""
    beacons = [
        {"name": f"b{i + 1}", "kind": "beacon", "x": x, "y": y, "radius": 6.0, "vision_range": 700.0}
        for i, (x, y) in enumerate(BEACONS)
    ]
    retrievers = [
        {"name": name, "kind": "retriever", "x": x, "y": y, "heading": h, "radius": r, "arm_length": ARM}
        for (name, r), (x, y, h) in zip(RETRIEVERS, layout.retrievers, strict=True)
    ]
    commands: list[dict[str, Any]] = [{"tick": 1, "cmd": "retrieve", "creature": "r1", "object": layout.target}]
    if layout.moved_to is not None:
        mx, my = layout.moved_to
        commands.append({"tick": MISCHIEF_TICK, "cmd": "move-object", "object": layout.target, "x": mx, "y": my})
    if layout.dropped is not None:
        dx, dy = layout.dropped
        drop = {"tick": MISCHIEF_TICK, "cmd": "add-obstacle", "object": "Dropped", "x": dx, "y": dy, "size": DROPPED}
        commands.append(drop)
    data: dict[str, Any] = {
        "name": f"maps-{navigation}-L{layout.index}",
        "radius": RADIUS,
        "max_ticks": max_ticks,
        "navigation": navigation,
        "objects": layout.objects,
        "creatures": [*beacons, *retrievers],
        "commands": commands,
    }
    sc = parse_scenario(data)
    faults = msgspec.structs.replace(sc.faults, loss=loss)
    if robot:
        faults = msgspec.structs.replace(faults, robot=parse_robot_specs([ROBOT], faults.robot))
    return msgspec.structs.replace(sc, faults=faults)


class MapRun(Struct, frozen=True, kw_only=True):
    """One line of maps.jsonl: one layout under one navigation and fault level, and what it cost."""

    layout: int
    navigation: str
    loss: float
    robot: bool
    mischief: bool
    ok: bool
    ticks: int
    help_requests: int
    stuck: int
    rf_bytes: int
    ops_per_tick: float  # the retrievers' mean ops a tick
    state_bytes: int  # the largest memory a retriever kept
    plans: int = 0
    violations: int = 0  # every checker's, summed (0 expected)
    map_error: float | None = None  # median distance of the maps' named entries from the truth at the end
    map_stale: float | None = None  # share of those entries more than 20 units off
    map_age: float | None = None  # median ticks since those entries were seen
    trace_digest: str = ""


def run_map(seed: int, index: int, navigation: str, loss: float, robot: bool, max_ticks: int = MAX_TICKS) -> MapRun:
    """Run one layout in this process (the in-process engine) and measure it."""
    from coop_actors.audit import Transcript
    from coop_actors.campaign.inproc import run_inproc

    layout = make_map_layout(seed, index)
    sc = map_scenario(layout, navigation, loss, robot, max_ticks)
    tr = Transcript(sc, seed + index)
    s = run_inproc(sc, seed + index, tr)
    retrievers = {c.name for c in sc.creatures if c.kind == "retriever"}
    acts = [a for by in tr.acts.values() for a in by.values() if a.sender in retrievers]
    stale = map_staleness(tr)
    return MapRun(
        layout=index,
        navigation=navigation,
        loss=loss,
        robot=robot,
        mischief=layout.moved_to is not None or layout.dropped is not None,
        ok=any(t.creature == "r1" and t.status == "done" for t in s.tasks),
        ticks=s.ticks,
        help_requests=sum(1 for e in s.events if e.kind == "help_requested"),
        stuck=sum(1 for e in s.events if e.kind == "stuck"),
        rf_bytes=sum(c.rf_bytes for c in s.counters.values()),
        ops_per_tick=round(sum(a.ops for a in acts) / max(1, len(acts)), 1),
        state_bytes=max((a.state_bytes for a in acts), default=0),
        plans=sum(1 for e in s.events if e.kind == "path_planned"),
        violations=sum(r.count for r in s.checks.audit.values()),
        map_error=stale.get("median_error"),
        map_stale=stale.get("stale_share"),
        map_age=stale.get("median_age"),
        trace_digest=s.trace_digest,
    )
