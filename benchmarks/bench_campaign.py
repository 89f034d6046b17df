"""Benchmark: campaign throughput, runs per minute of the paper scenario as real fleets, 2 at a time.

Each spawn mode runs the same campaign in the same invocation: fleets forked from a fork
server (the default) beside the baseline of one exec per process.
"""

# Run: python benchmarks/bench_campaign.py [--runs N] [--workers 2] [--loss P] [--max-ticks N]
#        [--modes fork,exec] [--json]
# Prints, per mode, runs/minute, seconds per run (wall, and inside the fleet) and the projected time of a
# 100-run campaign, then the ratio of the two.

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, cast

from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.runner import run_campaign
from coop_actors.campaign.settings import campaign_plan
from coop_actors.logs import configure_logging
from coop_actors.scenarios import resolve_scenario
from coop_actors.spawners import SpawnMode


def _median(xs: list[float | None]) -> float | None:
    known = [x for x in xs if x is not None]
    return round(statistics.median(known), 2) if known else None


def bench(runs: int, workers: int, loss: float, max_ticks: int | None, spawn: SpawnMode) -> dict[str, Any]:
    """Run a campaign of `runs` paper runs (seeds 1..runs) and measure it."""
    sc = resolve_scenario("paper")
    plan = campaign_plan("paper", sc, list(range(1, runs + 1)), [loss], max_ticks=max_ticks)
    with tempfile.TemporaryDirectory(prefix="bench-campaign-") as out:
        t0 = time.monotonic()
        result = asyncio.run(run_campaign(plan, sc, Path(out), workers, spawn=spawn))
        wall = time.monotonic() - t0
    records = result.records
    per_min = 60.0 * len(records) / wall
    return {
        "spawn": spawn,
        "runs": len(records),
        "workers": workers,
        "loss": loss,
        "wall_s": round(wall, 1),
        "runs_per_min": round(per_min, 1),
        "projected_100_runs_s": round(100 * 60.0 / per_min, 0),
        "median_run_wall_s": round(statistics.median(r.wall_s for r in records), 2),
        "median_startup_s": _median([r.timing.startup_s for r in records]),
        # A run whose world wrote no summary ticked for no known time (0 s): it is left out.
        "median_ticking_s": _median([r.timing.run_s or None for r in records]),
        "median_ticks": statistics.median(r.ticks for r in records),
        "succeeded": sum(1 for r in records if r.ok),
        "failed": [_failed(r) for r in records if not r.ok],
    }


def _failed(r: RunRecord) -> dict[str, Any]:
    return {
        "seed": r.seed,
        "outcome": r.outcome,
        "causes": [f.cause for f in r.failures],
        "checkers": r.failed_checkers,
        "missed_ticks": r.counters.missed_ticks,
        "reproduce": r.reproduce,
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--runs", type=int, default=20, help="paper runs per mode (default 20; 100 for the full figure)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--loss", type=float, default=0.0)
    ap.add_argument("--max-ticks", type=int, default=None)
    ap.add_argument("--modes", default="fork,exec", help="spawn modes to measure, in this order")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    configure_logging(json_lines=False, level=30)
    docs = []
    for mode in args.modes.split(","):
        if mode not in ("fork", "exec"):
            ap.error(f"--modes: {mode!r} is not fork or exec")
        doc = bench(args.runs, args.workers, args.loss, args.max_ticks, cast(SpawnMode, mode))
        docs.append(doc)
        if args.json:
            continue
        sys.stdout.write(
            f"[{mode}] {doc['runs']} paper runs (loss {doc['loss']:g}) with {doc['workers']} workers in "
            f"{doc['wall_s']} s: {doc['runs_per_min']} runs/min; median run {doc['median_run_wall_s']} s wall "
            f"(startup {doc['median_startup_s']} s, ticking {doc['median_ticking_s']} s, the rest teardown), "
            f"{doc['median_ticks']} ticks; {doc['succeeded']} succeeded; projected 100-run campaign: "
            f"{doc['projected_100_runs_s']:.0f} s ({doc['projected_100_runs_s'] / 60:.1f} min; target <= 3 min)\n",
        )
        for f in doc["failed"]:
            sys.stdout.write(f"  failed: {json.dumps(f)}\n")
        sys.stdout.flush()
    by_mode = {d["spawn"]: d for d in docs}
    if args.json:
        sys.stdout.write(json.dumps(docs) + "\n")
    elif "fork" in by_mode and "exec" in by_mode:
        ratio = by_mode["fork"]["runs_per_min"] / by_mode["exec"]["runs_per_min"]
        sys.stdout.write(f"fork server vs one exec per process: {ratio:.2f}x the runs per minute\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
