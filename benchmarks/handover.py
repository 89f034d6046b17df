"""The handover experiment: the paper's r3 killed for good at a random tick of its retrieval; is Cylinder1 home?

``python benchmarks/handover.py [--runs 200] [--engine inproc|fleet] [--out DIR]`` runs the paper scenario
with r3 SIGKILLed without restart at a tick drawn (from a fixed seed) in 2..KILL_MAX, under RF loss 0, 0.1,
0.2 and 0.3 in turn, each run its own seed. It prints how many delivered Cylinder1 (with a 95 % interval),
the split by loss, who carried the task on, and every run that failed with its class and why. Exit 1 when
any run is a `bug` or under 95 % of the runs succeed.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import random
import sys
import tempfile
from collections import Counter
from pathlib import Path

from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.runner import default_workers, run_campaign
from coop_actors.campaign.settings import Plan, RunSpec, Setting, run_key, scenario_digest, scenario_ref
from coop_actors.campaign.stats import wilson
from coop_actors.logs import configure_logging
from coop_actors.scenarios import resolve_scenario

LOSSES = (0.0, 0.1, 0.2, 0.3)
KILL_MAX = 200  # r3's retrieval of Cylinder1 takes 230 ticks or more: every kill falls inside it
TARGET = 0.95


def plan(runs: int) -> Plan:
    """Run i: loss LOSSES[i % 4], seed i + 1, r3 killed at a tick drawn from the experiment's own seed."""
    sc = resolve_scenario("paper")
    draw = random.Random(1990)
    digest = scenario_digest(sc)
    settings, specs = [], []
    for i in range(runs):
        s = Setting(loss=LOSSES[i % len(LOSSES)], kills=(f"r3@{draw.randint(2, KILL_MAX)}",))
        settings.append(s)
        specs.append(RunSpec(s, i + 1, run_key(digest, s, i + 1, None), i))
    return Plan(scenario_ref("paper"), sc.name, digest, settings, [r.seed for r in specs], None, specs)


def delivered(r: RunRecord) -> bool:
    return any(t.target == "Cylinder1" and t.status == "done" for t in r.tasks)


def report(records: list[RunRecord]) -> int:
    n, ok = len(records), sum(map(delivered, records))
    lo, hi = wilson(ok, n)
    print(f"{n} runs of paper, r3 killed without restart at a random tick in 2..{KILL_MAX}")
    print(f"Cylinder1 home: {ok}/{n} = {100 * ok / n:.1f} %  (95 % interval {100 * lo:.1f}-{100 * hi:.1f} %)")
    for loss in LOSSES:
        at = [r for r in records if r.settings.loss == loss]
        print(f"  loss {loss:<4g} {sum(map(delivered, at)):>4}/{len(at)}")
    carriers = Counter(next((t.by or t.creature for t in r.tasks if t.target == "Cylinder1"), "-") for r in records)
    print("carried on by: " + ", ".join(f"{k} {v}" for k, v in sorted(carriers.items())))
    classes = Counter(r.run_class for r in records)
    print("run classes: " + ", ".join(f"{k} {v}" for k, v in sorted(classes.items())))
    for r in sorted((r for r in records if not delivered(r) or r.run_class == "bug"), key=lambda r: r.index):
        task = next((t for t in r.tasks if t.target == "Cylinder1"), None)
        what = f"{task.status} ({task.reason or '-'}), handovers {task.handovers}" if task else "no task"
        print(f"  FAILED {r.setting} seed {r.seed}: {r.outcome} at {r.ticks}; {what}; {r.run_class}: {r.why or '-'}")
        print(f"         {r.reproduce}")
    bug = classes.get("bug", 0)
    return 0 if not bug and ok >= TARGET * n else 1


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", type=int, default=200)
    p.add_argument("--engine", choices=("inproc", "fleet"), default="inproc")
    p.add_argument("--workers", type=int, default=0)
    p.add_argument("--out", type=Path, default=None, help="results folder (default: a temporary one)")
    ns = p.parse_args()
    configure_logging(False, logging.ERROR)
    with tempfile.TemporaryDirectory() as tmp:
        out = ns.out or Path(tmp)
        pl = plan(ns.runs)
        result = asyncio.run(
            run_campaign(pl, resolve_scenario("paper"), out, ns.workers or default_workers(), engine=ns.engine)
        )
        return report(sorted(result.records, key=lambda r: r.index))


if __name__ == "__main__":
    sys.exit(main())
