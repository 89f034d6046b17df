"""Benchmark: the paper's 5-creature fleet on each bus profile, beside the zero-work floor of the same hops.

Runs alternate (paper on the router bus, paper on the world bus, then each floor), so a busy spell of
the machine falls on all of them alike. Each paper run is `coop run paper --seed 1 --no-trace` launched
in this process; its ticks/s is the world's own (first tick to last). The floor is the zero-work
lockstep of 5 answering processes on uvloop, through a router (``tcp``) or with the driver's session as
the router (``direct``), as in `coop bench fleet --options`. Digests are printed: every run must agree.
"""

# Run: python benchmarks/bench_paper.py [--repeat 7] [--bus router,world] [--json]

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import sys
from pathlib import Path
from typing import Any

from fleet_figures import cpu_per_tick, pss_of, ticking_cpu_per_tick
from floor import FLOOR_TRANSPORT, floor_run

from coop_actors.launcher import ZENOH_RUNTIME, BusProfile, RunConfig, launch, new_run_id
from coop_actors.scenarios import resolve_scenario
from protocol.summary import RunSummary

__all__ = ["paper_run"]

TARGET_TPS = 600.0


def paper_run(bus: BusProfile) -> RunSummary:
    """One `coop run paper --seed 1 --no-trace` on bus; its summary."""
    sc = resolve_scenario("paper")
    cfg = RunConfig(scenario=sc, seed=1, run_id=new_run_id(sc.name, 1), argv=["paper", "--seed", "1"], bus=bus)
    return asyncio.run(launch(cfg))


def inproc_rate() -> float:
    """The same run (seed 1) in the in-process engine: ticks/s of its whole wall time, the audit included."""
    import time

    from coop_actors.campaign.inproc import run_inproc

    t0 = time.perf_counter()
    s = run_inproc(resolve_scenario("paper"), 1)
    return s.ticks / (time.perf_counter() - t0)


def _median(xs: list[float]) -> float:
    return round(statistics.median(xs), 1) if xs else 0.0


def measure(buses: list[BusProfile], repeat: int, floor_ticks: int) -> list[dict[str, Any]]:
    """Alternating runs of the paper fleet and its floor on each bus; one row per bus."""
    tps: dict[str, list[float]] = {b: [] for b in buses}
    floors: dict[str, list[float]] = {b: [] for b in buses}
    digests: dict[str, set[str]] = {b: set() for b in buses}
    cpu: dict[str, list[float]] = {b: [] for b in buses}
    ticking: dict[str, list[float]] = {b: [] for b in buses}
    floor_cpu: dict[str, list[float]] = {b: [] for b in buses}
    pss: dict[str, list[float]] = {b: [] for b in buses}
    failed: dict[str, list[str]] = {b: [] for b in buses}
    inproc: list[float] = []
    for _ in range(repeat):
        inproc.append(inproc_rate())
        for b in buses:
            s = paper_run(b)
            if s.outcome != "done":
                failed[b].append(s.outcome)  # not a rate of 0: a run that did not finish has none
                continue
            tps[b].append(s.timing.ticks_per_s or 0.0)
            digests[b].add(s.trace_digest or "")
            cpu[b].extend(cpu_per_tick([s]))
            ticking[b].extend(ticking_cpu_per_tick([s]))
            pss[b].extend(kb / 1024 for kb in pss_of([s]))
        for b in buses:
            zero = floor_run(5, floor_ticks, "loop", transport=FLOOR_TRANSPORT[b], loop_impl="uvloop")
            floors[b].append(zero["ticks_per_s"])
            if zero["answer_cpu_us_per_tick"] is not None:
                floor_cpu[b].append(zero["answer_cpu_us_per_tick"])
    rows = []
    for b in buses:
        med, floor, alone = _median(tps[b]), _median(floors[b]), _median(inproc)
        # The fleet's period against the floor's period plus the in-process period: 1.0 would be a fleet whose
        # cost is its hops and its work and nothing else.
        gap = (1 / med) / (1 / floor + 1 / alone) if med and floor and alone else None
        rows.append(
            {
                "bus": b,
                "ticks_per_s": med,
                "runs_ticks_per_s": tps[b],
                "floor_ticks_per_s": floor,
                "floor_runs": floors[b],
                "of_floor": round(med / floor, 2) if floor else None,
                "inproc_ticks_per_s": alone,
                "period_over_floor_plus_inproc": round(gap, 2) if gap else None,
                "of_target": round(med / TARGET_TPS, 2),
                "creature_cpu_us_per_tick": _median(cpu[b]),
                # Its first step to its run's end only: what a tick costs, without the start-up and the leaving.
                "creature_ticking_cpu_us_per_tick": _median(ticking[b]),
                # A creature of the floor, which takes the tick and answers it and does nothing else.
                "floor_creature_cpu_us_per_tick": _median(floor_cpu[b]),
                "creature_pss_mb": _median(pss[b]),
                "digests": sorted(digests[b]),
                "failed": failed[b],
            }
        )
    return rows


def _main(argv: list[str]) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=7)
    p.add_argument("--bus", default="router,world", help="bus profiles (router, world)")
    p.add_argument("--floor-ticks", type=int, default=1000)
    p.add_argument("--json", action="store_true", help="stdout holds only the JSON document")
    p.add_argument("--profile", default=None, metavar="DIR", help="also sample one fleet: a profile per process in DIR")
    args = p.parse_args(argv)
    os.environ.setdefault("ZENOH_RUNTIME", ZENOH_RUNTIME)
    buses: list[BusProfile] = []
    for b in args.bus.split(","):
        if b not in ("router", "world"):
            p.error(f"--bus {b!r}: not router or world")
        buses.append(b)
    rows = measure(buses, args.repeat, args.floor_ticks)
    # Every run of every bus must be the one run: the same digest, and done.
    agree = len({d for r in rows for d in r["digests"]}) == 1 and not any(r["failed"] for r in rows)
    prof = None
    if args.profile:
        from paper_profile import profile_paper

        last = rows[-1]
        prof = profile_paper(
            Path(args.profile),
            last["creature_ticking_cpu_us_per_tick"] or None,
            last["floor_creature_cpu_us_per_tick"] or None,
        )
    if args.json:
        doc = {"repeat": args.repeat, "target_ticks_per_s": TARGET_TPS, "rows": rows, "agree": agree, "profile": prof}
        print(json.dumps(doc))
        return 0 if agree else 1
    print(
        f"the paper fleet (5 creatures, coop run paper --seed 1 --no-trace), medians of {args.repeat} alternating runs"
    )
    print(
        "| bus | paper ticks/s | zero-work floor, same hops | share of floor | in-process engine | fleet period /"
        " (floor + in-process) | of 600 | creature CPU a tick, whole process | while ticking | floor creature | PSS |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['bus']} | {r['ticks_per_s']} ({min(r['runs_ticks_per_s'])}-{max(r['runs_ticks_per_s'])})"
            f" | {r['floor_ticks_per_s']} | {r['of_floor']:.0%} | {r['inproc_ticks_per_s']}"
            f" | {r['period_over_floor_plus_inproc']}x | {r['of_target']:.0%}"
            f" | {r['creature_cpu_us_per_tick']:.0f} us | {r['creature_ticking_cpu_us_per_tick']:.0f} us"
            f" | {r['floor_creature_cpu_us_per_tick']:.0f} us | {r['creature_pss_mb']} MB |"
        )
    if len(rows) > 1:
        base = rows[0]
        for r in rows[1:]:
            print(
                f"{r['bus']} over {base['bus']}: fleet {r['ticks_per_s'] / max(1e-9, base['ticks_per_s']):.2f}x,"
                f" floor {r['floor_ticks_per_s'] / max(1e-9, base['floor_ticks_per_s']):.2f}x"
            )
    print("digests:", ", ".join(f"{r['bus']} {'/'.join(r['digests'])}" for r in rows))
    for r in rows:
        if r["failed"]:
            print(f"{r['bus']}: {len(r['failed'])} runs did not finish ({', '.join(r['failed'])})")
    if prof is not None:
        from paper_profile import profile_table

        print("\n".join(profile_table(prof)))
    if not agree:
        print("the runs disagree: not one digest, or a run that did not finish (exit 1)")
    return 0 if agree else 1


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
