"""Losing a beacon, by region: the beacon experiment's layouts with b1 killed at tick 1, beside the same runs whole.

``python benchmarks/lost_beacon.py [--layouts 80] [--vision 300,500,700] [--seed 1] [--workers N]`` runs, in
process, every layout of the beacon experiment (`coop_actors.campaign.beacons`) under its two diagonal beacons
twice: as it is, and with b1 (at (300, 200)) killed at tick 1. r1's target falls in b1's half of the work area
or in b2's (the nearer beacon site), so objects cover the whole area over the layouts. It prints, per vision
range and half, r1's success rate with and without b1 (95 % Wilson intervals), and the change.

The paper: losing a beacon "will only limit the overall system capability in a certain geographic area".
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from coop_actors.campaign.beacons import (
    MAX_TICKS,
    Placement,
    make_layout,
    outcome_of,
    rim_sites,
    scenario_data,
)
from coop_actors.campaign.stats import wilson
from protocol.scenario import parse_scenario

DIAGONAL = Placement("diagonal", 2)
B1, B2 = rim_sites(2)


def half_of(layout_seed: int, index: int) -> str:
    """Whose half of the work area r1's target lies in: the nearer diagonal beacon site's."""
    lay = make_layout(layout_seed, index)
    o = next(o for o in lay.objects if o.get("name") == lay.target)
    return "b1" if math.dist((o["x"], o["y"]), B1) <= math.dist((o["x"], o["y"]), B2) else "b2"


def one(seed: int, index: int, vision: float, lost: bool) -> tuple[int, float, bool, str, bool, int]:
    """One layout under the diagonal beacons, b1 killed at tick 1 or not: (index, vision, lost, half, ok, ticks)."""
    from coop_actors.campaign.inproc import run_inproc

    data = scenario_data(make_layout(seed, index), DIAGONAL, vision, MAX_TICKS)
    if lost:
        data["faults"] = {"kills": [{"creature": "b1", "tick": 1}]}
    sc = parse_scenario(data)
    r = outcome_of(run_inproc(sc, seed + index), sc, index, DIAGONAL, vision)
    return index, vision, lost, half_of(seed, index), r.ok, r.ticks


def _rate(ok: int, n: int) -> str:
    if not n:
        return "-"
    lo, hi = wilson(ok, n)
    return f"{ok / n:.2f} [{lo:.2f}, {hi:.2f}] n={n}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--layouts", type=int, default=80)
    ap.add_argument("--vision", default="300,500,700", help="vision ranges, comma-separated")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    visions = [float(v) for v in args.vision.split(",")]
    jobs = [(args.seed, i, v, lost) for v in visions for i in range(args.layouts) for lost in (False, True)]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(one, *zip(*jobs, strict=True), chunksize=4))
    took = time.perf_counter() - t0
    print(f"{'vision':>6} {'half':>4}  {'both beacons':<26} {'b1 killed at tick 1':<26} change")
    for v in visions:
        for half in ("b1", "b2", "all"):
            rows = [r for r in results if r[1] == v and (half == "all" or r[3] == half)]
            whole = [r for r in rows if not r[2]]
            lost = [r for r in rows if r[2]]
            a, b = sum(r[4] for r in whole), sum(r[4] for r in lost)
            change = f"{(b / len(lost) - a / len(whole)) * 100:+.0f} pts" if whole and lost else "-"
            print(f"{v:>6g} {half:>4}  {_rate(a, len(whole)):<26} {_rate(b, len(lost)):<26} {change}")
    print(f"({len(results)} runs, {took:.0f} s, {args.workers} workers)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
