"""Benchmark: what a secure run costs, the same fleets with and without ``--secure`` side by side, in one run.

A secure run's router speaks mutual TLS only and checks every message against the run's access
policy; each fleet is run alternately plain and secure, and the figures are medians over repeats.
"""

# Run: python benchmarks/bench_secure.py [--sizes 20,50] [--ticks 600] [--repeat 3] [--json]

from __future__ import annotations

import argparse
import asyncio
import json
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any

from bench_fleet import swarm_scenario

from coop_actors.keys import make_keys
from coop_actors.launcher import RunConfig, launch, new_run_id
from coop_actors.scenarios import resolve_scenario
from protocol.scenario import Scenario, parse_scenario
from protocol.summary import RunSummary

__all__ = ["main"]


def _run(sc: Scenario, secure: str | None) -> RunSummary:
    cfg = RunConfig(scenario=sc, seed=1, run_id=new_run_id(sc.name, 1), secure=secure, bus="router")
    return asyncio.run(launch(cfg))


def _measure(label: str, sc: Scenario, keys: Path, repeat: int) -> dict[str, Any]:
    """Run sc plain and secure, alternately, repeat times each; medians and the secure/plain ratios."""
    make_keys(keys, [c.name for c in sc.creatures], ["127.0.0.1"])
    runs: dict[str, list[RunSummary]] = {"plain": [], "secure": []}
    for _ in range(repeat):
        runs["plain"].append(_run(sc, None))
        runs["secure"].append(_run(sc, str(keys)))
    row: dict[str, Any] = {"fleet": label, "creatures": len(sc.creatures)}
    for mode, rs in runs.items():
        digests = {r.trace_digest for r in rs}
        row[mode] = {
            "ticks_per_s": statistics.median(r.timing.ticks_per_s or 0.0 for r in rs),
            "startup_s": statistics.median(r.timing.startup_s or 0.0 for r in rs),
            "missed_ticks": sum(c.missed_ticks for r in rs for c in r.counters.values()),
            "runs_ticks_per_s": [r.timing.ticks_per_s for r in rs],
            "digests": sorted(digests),
        }
    row["secure_over_plain"] = round(row["secure"]["ticks_per_s"] / max(1e-9, row["plain"]["ticks_per_s"]), 2)
    row["same_digest"] = row["plain"]["digests"] == row["secure"]["digests"]
    return row


def main(argv: list[str] | None = None) -> int:
    """Measure the paper fleet and wanderer swarms with and without --secure; print one line per fleet."""
    p = argparse.ArgumentParser(description=__doc__)
    p.add_argument("--sizes", default="20,50", help="swarm sizes (creature processes) beside the paper fleet")
    p.add_argument("--ticks", type=int, default=600, help="ticks per swarm run")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--json", action="store_true", help="print one JSON document on stdout (the lines on stderr)")
    args = p.parse_args(argv)
    stream = sys.stderr if args.json else sys.stdout
    fleets: list[tuple[str, Scenario]] = [("paper", resolve_scenario("paper"))]
    fleets += [(f"swarm-{n}", parse_scenario(swarm_scenario(n, args.ticks))) for n in map(int, args.sizes.split(","))]
    rows = []
    with tempfile.TemporaryDirectory(prefix="coop-bench-keys-") as d:
        for label, sc in fleets:
            row = _measure(label, sc, Path(d) / label, args.repeat)
            rows.append(row)
            plain, secure = row["plain"], row["secure"]
            print(
                f"{label:>9} ({row['creatures']:>3} creatures): plain {plain['ticks_per_s']:7.1f} ticks/s,"
                f" secure {secure['ticks_per_s']:7.1f} ticks/s ({row['secure_over_plain']:.2f}x);"
                f" first tick {plain['startup_s']:.3f} s / {secure['startup_s']:.3f} s;"
                f" missed ticks {plain['missed_ticks']} / {secure['missed_ticks']};"
                f" same digest: {row['same_digest']}",
                file=stream,
                flush=True,
            )
    if args.json:
        print(json.dumps({"fleets": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
