"""Running the beacon experiment (in-process workers, or real fleets) and writing its table."""

from __future__ import annotations

import argparse
import asyncio
import csv
from pathlib import Path

import msgspec
from rich.markup import escape
from rich.table import Table

from coop_actors.campaign.beacons import (
    PLACEMENTS,
    Placement,
    PlacementSummary,
    Retrieval,
    make_layout,
    outcome_of,
    run_layout,
    scenario_data,
    summarise_beacons,
    to_toml,
)
from coop_actors.campaign.pool import run_pool
from coop_actors.campaign.report import CampaignProgress
from coop_actors.campaign.runner import run_fleet, run_timeout_for
from protocol.scenario import parse_scenario
from protocol.summary import RunSummary

__all__ = ["render_beacons", "run_beacons", "write_beacons"]


Job = tuple[int, Placement, float]  # layout, placement, vision range


def _inproc(ns: argparse.Namespace, jobs: list[Job], workers: int, prog: CampaignProgress) -> list[Retrieval]:
    calls = [(ns.seed, i, p, vision, ns.max_ticks, ns.radio) for i, p, vision in jobs]
    return run_pool(run_layout, calls, workers, prog)


async def _fleets(
    ns: argparse.Namespace, jobs: list[Job], workers: int, out: Path, prog: CampaignProgress
) -> list[Retrieval]:
    layouts = out / "layouts"
    layouts.mkdir(exist_ok=True)
    sem = asyncio.Semaphore(workers)
    results: list[Retrieval] = []

    async def one(i: int, p: Placement, vision: float) -> None:
        layout = make_layout(ns.seed, i)
        path = layouts / f"L{i}-{p.placement}{p.beacons}-v{vision:g}.toml"
        data = scenario_data(layout, p, vision, ns.max_ticks, ns.radio)
        path.write_text(to_toml(data))
        async with sem:
            argv = [str(path.resolve()), "--seed", str(ns.seed + i), "--no-trace"]
            res = await run_fleet(argv, run_timeout_for(ns.max_ticks))
        # A run that printed no summary is a failed retrieval (it has no tasks).
        summary = res.summary if res.summary is not None else RunSummary(run_id="", seed=ns.seed + i)
        results.append(outcome_of(summary, parse_scenario(data), i, p, vision))
        prog.record(results[-1])

    await asyncio.gather(*(one(*job) for job in jobs))
    return results


def run_beacons(ns: argparse.Namespace, workers: int, out: Path, prog: CampaignProgress) -> list[Retrieval]:
    """Every layout under every placement and vision range; one result per retrieval, in that order."""
    jobs = [(i, p, v) for v in ns.vision_ranges for i in range(ns.layouts) for p in PLACEMENTS]
    prog.start(len(jobs), 0)
    if ns.engine == "fleet":
        results = asyncio.run(_fleets(ns, jobs, workers, out, prog))
    else:
        results = _inproc(ns, jobs, workers, prog)
    order = {(p.placement, p.beacons): k for k, p in enumerate(PLACEMENTS)}
    return sorted(results, key=lambda r: (r.vision_range, r.layout, order[(r.placement, r.beacons)]))


def write_beacons(results: list[Retrieval], out: Path) -> list[PlacementSummary]:
    """beacons.jsonl (one line per retrieval) and beacons.csv (one row per placement); returns the rows."""
    encoder = msgspec.json.Encoder()
    with open(out / "beacons.jsonl", "wb") as f:
        for r in results:
            f.write(encoder.encode(r) + b"\n")
    rows = summarise_beacons(results)
    with open(out / "beacons.csv", "w", newline="") as f:
        w = csv.writer(f)
        head = ["vision_range", "beacons", "placement", "layouts", "successes", "success_rate"]
        w.writerow([*head, "ci95_lo", "ci95_hi", "helped", "causes"])
        for row in rows:
            causes = ";".join(f"{k}={v}" for k, v in row.causes.items())
            cells = [f"{row.vision_range:g}", row.beacons, row.placement, row.layouts, row.successes, row.success_rate]
            w.writerow([*cells, *row.ci95, row.helped, causes])
    return rows


def render_beacons(rows: list[PlacementSummary], title: str) -> Table:
    """The experiment's table: success with its Wilson interval and why retrievals failed."""
    t = Table(title=title)
    for col in ("vision", "beacons", "placement", "layouts", "success (95% CI)", "helped", "median ticks", "failures"):
        t.add_column(col)
    for r in rows:
        lo, hi = r.ci95
        mark = "  ← paper: over half" if r.placement == "diagonal" else ""
        t.add_row(
            f"{r.vision_range:g}",
            str(r.beacons),
            r.placement,
            str(r.layouts),
            escape(f"{r.success_rate:.2f} [{lo:.2f}, {hi:.2f}]{mark}"),
            str(r.helped),
            str(r.median_ticks if r.median_ticks is not None else "-"),
            ", ".join(f"{k}:{v}" for k, v in r.causes.items()) or "-",
        )
    return t
