"""The paper's beacon experiment on its own terms: the Figure 1 co-op on seeded random layouts.

The model (fixed before any run, the same for every placement and vision range, so they are compared
on the same layouts): a work area of radius 400 (the paper scenario's); 8-10 candidate objects of
random shape (cylinder radius 10-20, block half-side 10-24, triangle circumradius 14-30, as in Figure
1) and heading at random positions, at least 10 units apart (the gap between Block2 and Triangle4 in
the paper's Figure 3, so some passages are too narrow to pass) and clear of every beacon site; three
retrievers (radius 10, 12 and 16, arm 40: the paper scenario's r1, r2, r3) at random clear positions.
One of them, r1, is sent for a random object at tick 1; the other two stay idle and answer its help
requests, as in Figure 1.

Beacons (radius 6) are set (a) two at a diagonal across the work area, at the paper scenario's sites
(300, 200) and (-300, -200); (b) a pair on one side: the same rim circle (radius 361), 90 degrees
apart from (300, 200); (c) 1, 3 or 4 evenly spaced on that circle starting from (300, 200); (d) 2 or
4 at random clear positions. Every placement runs at each vision range asked for: the shipped
scenarios' own 700 by default, and a sweep (300-900) shows where the paper's claim holds. Two diagonal
beacons cover about 56 % of the area at 300, 86 % at 400, and one beacon about 95 % at 700. Line of
sight is blocked by objects (the world's `:locate`). A retrieval succeeds when r1's task is done
within the tick limit: the plan never gives up, so a failure is a retrieval still unfinished then.
"""

from __future__ import annotations

import math
import random
from collections import Counter
from dataclasses import dataclass
from typing import Any

import msgspec
from msgspec import Struct

from coop_actors.campaign.classify import failures
from coop_actors.campaign.context import context_of
from coop_actors.campaign.stats import percentile, wilson
from protocol.radio import Radio, circumradius
from protocol.scenario import Scenario, parse_scenario
from protocol.summary import RunSummary

__all__ = [
    "PLACEMENTS",
    "VISION_SWEEP",
    "Layout",
    "Placement",
    "PlacementSummary",
    "Retrieval",
    "beacon_sites",
    "make_layout",
    "outcome_of",
    "run_layout",
    "scenario_for",
    "summarise_beacons",
    "to_toml",
]

RADIUS = 400.0
VISION_RANGE = 700.0  # the shipped scenarios' own
VISION_SWEEP = (300.0, 500.0, 700.0, 900.0)
MAX_TICKS = 1500
GAP = 10.0
BEACON_RADIUS = 6.0
RETRIEVERS = (("r1", 12.0), ("r2", 10.0), ("r3", 16.0))  # r1 is sent; the paper's r2, r1 and r3 sizes
ARM_LENGTH = 40.0
RIM = math.hypot(300.0, 200.0)  # the paper scenario's beacons sit this far from the centre ...
RIM_ANGLE = math.atan2(200.0, 300.0)  # ... on this diagonal
SIZES = {"cylinder": (10.0, 20.0), "block": (10.0, 24.0), "triangle": (14.0, 30.0)}


@dataclass(frozen=True, slots=True)
class Placement:
    """How beacons are set: ``diagonal`` (2), ``side`` (2, 90 degrees apart), ``rim`` (n evenly spaced), ``random``."""

    placement: str
    beacons: int


PLACEMENTS = (
    Placement("diagonal", 2),
    Placement("side", 2),
    Placement("random", 2),
    Placement("rim", 1),
    Placement("rim", 3),
    Placement("rim", 4),
    Placement("random", 4),
)


def rim_sites(n: int) -> list[tuple[float, float]]:
    """n sites evenly spaced on the rim circle, the first at the paper's (300, 200)."""
    return [
        (
            round(RIM * math.cos(RIM_ANGLE + 2 * math.pi * k / n), 1),
            round(RIM * math.sin(RIM_ANGLE + 2 * math.pi * k / n), 1),
        )
        for k in range(n)
    ]


SIDE_SITES = [rim_sites(4)[0], rim_sites(4)[1]]
FIXED_SITES = sorted({xy for n in (1, 2, 3, 4) for xy in rim_sites(n)})


@dataclass(frozen=True, slots=True)
class Layout:
    """One seeded layout: objects, the retrievers' starts (x, y, heading), r1's target, sites for random beacons."""

    index: int
    objects: list[dict[str, Any]]
    retrievers: list[tuple[float, float, int]]
    target: str
    random_sites: list[tuple[float, float]]


def _point(rng: random.Random, limit: float) -> tuple[float, float]:
    r, a = limit * math.sqrt(rng.random()), rng.uniform(0.0, 2 * math.pi)
    return round(r * math.cos(a), 1), round(r * math.sin(a), 1)


def _clear(x: float, y: float, r: float, others: list[tuple[float, float, float]]) -> bool:
    return all(math.hypot(x - ox, y - oy) >= r + orad + GAP for ox, oy, orad in others)


def make_layout(seed: int, index: int) -> Layout:
    """Layout number index of the experiment seeded with seed."""
    rng = random.Random(f"beacons:{seed}:{index}")
    taken: list[tuple[float, float, float]] = [(x, y, BEACON_RADIUS) for x, y in FIXED_SITES]
    objects: list[dict[str, Any]] = []
    for i in range(rng.randint(8, 10)):
        shape = rng.choice(sorted(SIZES))
        size = round(rng.uniform(*SIZES[shape]), 1)
        cc = circumradius(shape, size)
        for _ in range(2000):
            x, y = _point(rng, RADIUS - cc - GAP)
            if _clear(x, y, cc, taken):
                break
        else:
            continue  # a crowded layout keeps fewer objects
        taken.append((x, y, cc))
        name = f"{shape.capitalize()}{i + 1}"
        objects.append({"name": name, "shape": shape, "size": size, "x": x, "y": y, "heading": rng.randrange(360)})
    starts: list[tuple[float, float, int]] = []
    for _, radius in RETRIEVERS:
        for _ in range(5000):
            rx, ry = _point(rng, RADIUS - radius - GAP)
            if _clear(rx, ry, radius, taken):
                break
        taken.append((rx, ry, radius))
        starts.append((rx, ry, rng.randrange(360)))
    target = str(rng.choice(objects)["name"])
    sites: list[tuple[float, float]] = []
    # Random beacons need only be clear of objects and the retriever, not of the fixed sites.
    others = taken[len(FIXED_SITES) :]
    while len(sites) < 4:
        x, y = _point(rng, RADIUS - BEACON_RADIUS - 2)
        if _clear(x, y, BEACON_RADIUS, others):
            sites.append((x, y))
            others.append((x, y, BEACON_RADIUS))
    return Layout(index, objects, starts, target, sites)


def beacon_sites(layout: Layout, p: Placement) -> list[tuple[float, float]]:
    """Where the beacons of placement p stand in this layout."""
    if p.placement in ("diagonal", "rim"):  # two diagonal beacons are the rim's two, opposite each other
        return rim_sites(p.beacons)
    if p.placement == "side":
        return SIDE_SITES
    return layout.random_sites[: p.beacons]


def scenario_data(
    layout: Layout,
    p: Placement,
    vision_range: float = VISION_RANGE,
    max_ticks: int = MAX_TICKS,
    radio: Radio | None = None,
) -> dict[str, Any]:
    """The scenario (as a TOML-shaped dict) of one layout under one placement."""
    beacons = [
        {"name": f"b{i + 1}", "kind": "beacon", "x": x, "y": y, "radius": BEACON_RADIUS, "vision_range": vision_range}
        for i, (x, y) in enumerate(beacon_sites(layout, p))
    ]
    retrievers = [
        {"name": name, "kind": "retriever", "x": x, "y": y, "heading": heading, "radius": r, "arm_length": ARM_LENGTH}
        for (name, r), (x, y, heading) in zip(RETRIEVERS, layout.retrievers, strict=True)
    ]
    data: dict[str, Any] = {
        "name": f"beacons-{p.placement}{p.beacons}-v{vision_range:g}-L{layout.index}",
        "radius": RADIUS,
        "max_ticks": max_ticks,
        "objects": layout.objects,
        "creatures": [*beacons, *retrievers],
        "commands": [{"tick": 1, "cmd": "retrieve", "creature": "r1", "object": layout.target}],
    }
    if radio is not None and radio.on:
        data["faults"] = {"radio": msgspec.to_builtins(radio)}
    return data


def scenario_for(
    layout: Layout,
    p: Placement,
    vision_range: float = VISION_RANGE,
    max_ticks: int = MAX_TICKS,
    radio: Radio | None = None,
) -> Scenario:
    """The validated Scenario of one layout under one placement."""
    return parse_scenario(scenario_data(layout, p, vision_range, max_ticks, radio))


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def _tables(prefix: str, table: dict[str, Any]) -> list[str]:
    lines = ["", f"[{prefix}]", *(f"{k} = {_toml_value(v)}" for k, v in table.items() if not isinstance(v, dict))]
    for k, v in table.items():
        if isinstance(v, dict):
            lines += _tables(f"{prefix}.{k}", v)
    return lines


def to_toml(data: dict[str, Any]) -> str:
    """A scenario dict (scalars, nested tables and arrays of flat tables) as TOML text."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, list | dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += _tables(k, v)
    for k, v in data.items():
        if isinstance(v, list):
            for item in v:
                lines += ["", f"[[{k}]]", *(f"{ik} = {_toml_value(iv)}" for ik, iv in item.items())]
    return "\n".join(lines) + "\n"


class Retrieval(Struct, frozen=True, kw_only=True):
    """One line of beacons.jsonl: one layout under one placement, did the retrieval succeed, and if not, why."""

    layout: int
    placement: str
    beacons: int
    ok: bool
    ticks: int = 0
    cause: str = ""
    reason: str = ""
    located_by: str | None = None
    trace_digest: str = ""
    vision_range: float = VISION_RANGE
    helped: bool = False  # another retriever claimed one of r1's help requests


def outcome_of(summary: RunSummary, sc: Scenario, layout: int, p: Placement, vision_range: float) -> Retrieval:
    """How r1's retrieval in one run went, read from its summary."""
    fails = failures(summary, context_of(sc))
    located = [e for e in summary.events if e.kind == "located" and e.creature == "r1"]
    return Retrieval(
        layout=layout,
        placement=p.placement,
        beacons=p.beacons,
        vision_range=vision_range,
        helped=any(e.kind == "help_claimed" and e.other == "r1" for e in summary.events),
        ok=any(t.creature == "r1" and t.status == "done" for t in summary.tasks),
        ticks=summary.ticks,
        cause=fails[0].cause if fails else "",
        reason=fails[0].reason if fails else "",
        located_by=located[0].by if located else None,
        trace_digest=summary.trace_digest,
    )


def run_layout(
    seed: int, index: int, p: Placement, vision_range: float, max_ticks: int, radio: Radio | None = None
) -> Retrieval:
    """Run one layout under one placement in this process (the in-process engine)."""
    from coop_actors.campaign.inproc import run_inproc

    sc = scenario_for(make_layout(seed, index), p, vision_range, max_ticks, radio)
    return outcome_of(run_inproc(sc, seed + index), sc, index, p, vision_range)


class PlacementSummary(Struct, frozen=True, kw_only=True):
    """One placement over every layout: how often the retrieval succeeded (with its Wilson interval), and why not."""

    beacons: int
    placement: str
    layouts: int
    successes: int
    success_rate: float
    ci95: tuple[float, float]
    median_ticks: float | None = None
    causes: dict[str, int] = {}
    vision_range: float = VISION_RANGE
    helped: int = 0  # retrievals in which another retriever came to help


def summarise_beacons(results: list[Retrieval]) -> list[PlacementSummary]:
    """One summary per vision range and placement that has results, ranges ascending, placements as PLACEMENTS."""
    out: list[PlacementSummary] = []
    for vision in sorted({r.vision_range for r in results}):
        out.extend(_summaries([r for r in results if r.vision_range == vision], vision))
    return out


def _summaries(results: list[Retrieval], vision: float) -> list[PlacementSummary]:
    out: list[PlacementSummary] = []
    for p in PLACEMENTS:
        rs = [r for r in results if r.placement == p.placement and r.beacons == p.beacons]
        if not rs:
            continue
        ok = sum(1 for r in rs if r.ok)
        lo, hi = wilson(ok, len(rs))
        causes = Counter(r.cause for r in rs if not r.ok)
        out.append(
            PlacementSummary(
                beacons=p.beacons,
                placement=p.placement,
                layouts=len(rs),
                successes=ok,
                success_rate=round(ok / len(rs), 4),
                ci95=(round(lo, 4), round(hi, 4)),
                median_ticks=percentile([r.ticks for r in rs if r.ok], 50),
                causes=dict(sorted(causes.items(), key=lambda kv: -kv[1])),
                vision_range=vision,
                helped=sum(1 for r in rs if r.helped),
            )
        )
    return out
