"""The paper's beacon experiment: seeded random layouts, one retrieval each, under several beacon placements.

The model (fixed before any run, the same for every placement, so placements are compared on the
same layouts): a work area of radius 400 (the paper scenario's); 8-10 candidate objects of random
shape (cylinder radius 10-20, block half-side 10-24, triangle circumradius 14-30, as in Figure 1) and
heading at random positions, at least 10 units apart (the gap between Block2 and Triangle4 in the
paper's Figure 3, so some passages are too narrow to pass) and clear of every beacon site; one
retriever (radius 12, arm 40: the paper scenario's r2) at a random clear position, sent for a random
object at tick 1. Beacons (radius 6) are set (a) two at a diagonal across the work area, at the paper
scenario's sites (300, 200) and (-300, -200); (b) 1, 3 or 4 evenly spaced on the same rim circle
(radius 361) starting from (300, 200); (c) 2 or 4 at random clear positions. Vision range 400 (the
work-area radius): the paper gives vision only "a limiting range"; at one radius a beacon on the rim
sees about the near half of the area, so no single beacon covers it and two opposite ones can
between them, which is the regime the paper's placement claim is about. Line of sight is blocked by
objects (the world's `:locate`). A retrieval succeeds when the task is done within the tick limit.
"""

from __future__ import annotations

import math
import random
from collections import Counter
from dataclasses import dataclass
from typing import Any

from msgspec import Struct

from coop_actors.campaign.classify import failures
from coop_actors.campaign.context import context_of
from coop_actors.campaign.stats import percentile, wilson
from protocol.scenario import Scenario, parse_scenario
from protocol.summary import RunSummary

__all__ = [
    "PLACEMENTS",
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
VISION_RANGE = 400.0
MAX_TICKS = 600
GAP = 10.0
BEACON_RADIUS = 6.0
RETRIEVER_RADIUS = 12.0
ARM_LENGTH = 40.0
RIM = math.hypot(300.0, 200.0)  # the paper scenario's beacons sit this far from the centre ...
RIM_ANGLE = math.atan2(200.0, 300.0)  # ... on this diagonal
SIZES = {"cylinder": (10.0, 20.0), "block": (10.0, 24.0), "triangle": (14.0, 30.0)}


@dataclass(frozen=True, slots=True)
class Placement:
    """How beacons are set: ``diagonal`` (2), ``rim`` (n evenly spaced) or ``random`` (n at random)."""

    placement: str
    beacons: int


PLACEMENTS = (
    Placement("diagonal", 2),
    Placement("rim", 1),
    Placement("rim", 3),
    Placement("rim", 4),
    Placement("random", 2),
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


FIXED_SITES = sorted({xy for n in (1, 2, 3, 4) for xy in rim_sites(n)})


def _cc(shape: str, size: float) -> float:
    return size * math.sqrt(2.0) if shape == "block" else size


@dataclass(frozen=True, slots=True)
class Layout:
    """One seeded layout: objects, the retriever's start, its target, and sites for random beacons."""

    index: int
    objects: list[dict[str, Any]]
    retriever: tuple[float, float, int]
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
        cc = _cc(shape, size)
        for _ in range(2000):
            x, y = _point(rng, RADIUS - cc - GAP)
            if _clear(x, y, cc, taken):
                break
        else:
            continue  # a crowded layout keeps fewer objects
        taken.append((x, y, cc))
        name = f"{shape.capitalize()}{i + 1}"
        objects.append({"name": name, "shape": shape, "size": size, "x": x, "y": y, "heading": rng.randrange(360)})
    for _ in range(5000):
        rx, ry = _point(rng, RADIUS - RETRIEVER_RADIUS - GAP)
        if _clear(rx, ry, RETRIEVER_RADIUS, taken):
            break
    taken.append((rx, ry, RETRIEVER_RADIUS))
    target = str(rng.choice(objects)["name"])
    sites: list[tuple[float, float]] = []
    # Random beacons need only be clear of objects and the retriever, not of the fixed sites.
    others = taken[len(FIXED_SITES) :]
    while len(sites) < 4:
        x, y = _point(rng, RADIUS - BEACON_RADIUS - 2)
        if _clear(x, y, BEACON_RADIUS, others):
            sites.append((x, y))
            others.append((x, y, BEACON_RADIUS))
    return Layout(index, objects, (rx, ry, rng.randrange(360)), target, sites)


def beacon_sites(layout: Layout, p: Placement) -> list[tuple[float, float]]:
    """Where the beacons of placement p stand in this layout."""
    if p.placement in ("diagonal", "rim"):  # two diagonal beacons are the rim's two, opposite each other
        return rim_sites(p.beacons)
    return layout.random_sites[: p.beacons]


def scenario_data(
    layout: Layout, p: Placement, vision_range: float = VISION_RANGE, max_ticks: int = MAX_TICKS
) -> dict[str, Any]:
    """The scenario (as a TOML-shaped dict) of one layout under one placement."""
    beacons = [
        {"name": f"b{i + 1}", "kind": "beacon", "x": x, "y": y, "radius": BEACON_RADIUS, "vision_range": vision_range}
        for i, (x, y) in enumerate(beacon_sites(layout, p))
    ]
    rx, ry, heading = layout.retriever
    retriever = {
        "name": "r1",
        "kind": "retriever",
        "x": rx,
        "y": ry,
        "heading": heading,
        "radius": RETRIEVER_RADIUS,
        "arm_length": ARM_LENGTH,
    }
    return {
        "name": f"beacons-{p.placement}{p.beacons}-L{layout.index}",
        "radius": RADIUS,
        "max_ticks": max_ticks,
        "objects": layout.objects,
        "creatures": [*beacons, retriever],
        "commands": [{"tick": 1, "cmd": "retrieve", "creature": "r1", "object": layout.target}],
    }


def scenario_for(
    layout: Layout, p: Placement, vision_range: float = VISION_RANGE, max_ticks: int = MAX_TICKS
) -> Scenario:
    """The validated Scenario of one layout under one placement."""
    return parse_scenario(scenario_data(layout, p, vision_range, max_ticks))


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return repr(v)


def to_toml(data: dict[str, Any]) -> str:
    """A scenario dict (scalars and arrays of flat tables) as TOML text."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, list)]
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


def outcome_of(summary: RunSummary, sc: Scenario, layout: int, p: Placement) -> Retrieval:
    """How the retrieval of one run went, read from its summary."""
    fails = failures(summary, context_of(sc))
    located = [e for e in summary.events if e.kind == "located"]
    return Retrieval(
        layout=layout,
        placement=p.placement,
        beacons=p.beacons,
        ok=bool(summary.tasks) and all(t.status == "done" for t in summary.tasks),
        ticks=summary.ticks,
        cause=fails[0].cause if fails else "",
        reason=fails[0].reason if fails else "",
        located_by=located[0].by if located else None,
        trace_digest=summary.trace_digest,
    )


def run_layout(seed: int, index: int, p: Placement, vision_range: float, max_ticks: int) -> Retrieval:
    """Run one layout under one placement in this process (the in-process engine)."""
    from coop_actors.campaign.inproc import run_inproc

    sc = scenario_for(make_layout(seed, index), p, vision_range, max_ticks)
    return outcome_of(run_inproc(sc, seed + index), sc, index, p)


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


def summarise_beacons(results: list[Retrieval]) -> list[PlacementSummary]:
    """One summary per placement that has results, in the order of PLACEMENTS."""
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
            )
        )
    return out
