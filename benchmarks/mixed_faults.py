"""Fair RF faults and fair robot faults at once, over seven built-in scenarios: does any run come out a `bug`?

``python benchmarks/mixed_faults.py [--seeds 1..24] [--engine inproc|fleet] [--out DIR]`` runs one campaign
per scenario: loss 0, 0.15 and 0.3 with latency 1..3 and duplication 0.1, times two levels of robot faults
(every kind at once, at its fair level of `protocol.robot.FAIR` and at half of it), times the seeds. It
prints a table per scenario (runs, done, fault-explained, bug) and every bug run with its reproduce line.
Exit 1 on any bug run.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path

from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.runner import Engine, default_workers, run_campaign
from coop_actors.campaign.settings import campaign_plan
from coop_actors.logs import configure_logging
from coop_actors.scenarios import resolve_scenario
from protocol.notation import parse_seeds

SCENARIOS = ("paper", "rescue-restart", "tug", "crowded", "same-target", "blocked-path", "moved-target")
LOSSES = [0.0, 0.15, 0.3]
LIGHT = (
    "sonar_miss=0.05,sonar_phantom=0.02,sonar_noise=2,vision_fail=0.1,vision_misread=0.05,vision_noise=3,"
    "slip=0.1,drift=3,stall=0.02,grasp_fail=0.2,tow_slip=0.02,loop_stall=0.02"
)
HALF = (
    "sonar_miss=0.025,sonar_phantom=0.01,sonar_noise=1,vision_fail=0.05,vision_misread=0.025,vision_bias=0.005,"
    "vision_noise=1.5,slip=0.05,drift=1.5,stall=0.01,grasp_fail=0.1,tow_slip=0.01,loop_stall=0.01"
)
ROBOTS: list[tuple[str, ...]] = [(LIGHT,), (HALF,)]


def run_all(seeds: list[int], out: Path, workers: int, engine: Engine) -> dict[str, list[RunRecord]]:
    """One campaign per scenario under out; its records by scenario."""
    by: dict[str, list[RunRecord]] = {}
    for name in SCENARIOS:
        sc = resolve_scenario(name)
        plan = campaign_plan(name, sc, seeds, LOSSES, [(1, 3)], [0.1], robots=ROBOTS)
        result = asyncio.run(run_campaign(plan, sc, out / name, workers, engine=engine))
        by[name] = sorted(result.records, key=lambda r: r.index)
        print(f"{name}: {len(by[name])} runs", file=sys.stderr, flush=True)
    return by


def report(by: dict[str, list[RunRecord]], took: float) -> int:
    print(f"{'scenario':<16} {'runs':>5} {'done':>5} {'fault-explained':>16} {'bug':>4}  median ticks")
    total: Counter[str] = Counter()
    for name, records in by.items():
        c = Counter(r.run_class for r in records)
        done = sum(r.outcome == "done" for r in records)
        ticks = sorted(r.ticks for r in records)
        med = ticks[len(ticks) // 2] if ticks else 0
        print(f"{name:<16} {len(records):>5} {done:>5} {c['fault-explained']:>16} {c['bug']:>4}  {med}")
        total.update(c)
        total["runs"] += len(records)
        total["done"] += done
    print(f"{'all':<16} {total['runs']:>5} {total['done']:>5} {total['fault-explained']:>16} {total['bug']:>4}")
    explained = Counter(r.why.split(":")[0] for rs in by.values() for r in rs if r.run_class == "fault-explained")
    if explained:
        print("fault-explained by: " + ", ".join(f"{k} ({v})" for k, v in explained.most_common()))
    for rs in by.values():
        for r in rs:
            if r.run_class == "bug":
                print(f"  BUG {r.scenario} {r.setting} seed {r.seed}: {r.why}\n      {r.reproduce}")
    print(f"({took:.0f} s)")
    return 1 if total["bug"] else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="1..24")
    p.add_argument("--engine", choices=("inproc", "fleet"), default="inproc")
    p.add_argument("--workers", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="results folder (default: a temporary one)")
    ns = p.parse_args()
    configure_logging(False, logging.ERROR)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        by = run_all(parse_seeds(ns.seeds), ns.out or Path(tmp), ns.workers or default_workers(), ns.engine)
        return report(by, time.monotonic() - t0)


if __name__ == "__main__":
    sys.exit(main())
