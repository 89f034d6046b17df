"""Hops and ticks to locate: r1's locates over the beacon experiment's layouts, under every beacon placement.

``python benchmarks/locate_hops.py [--layouts 40] [--seed 1] [--vision 700] [--workers N]`` runs, in process,
each layout of `coop_actors.campaign.beacons` under each placement twice: with the chain's order as it is
(creatures heard to have vision first), and as a baseline in plain roster order (the same code with the
seers ignored). Per order and placement it prints the median and mean hops of r1's locates (its first and
all of them), the median ticks from its retrieve command to its first answer, the mean ticks from asking
to each answer, and how many retrievals were done.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

from coop_actors.campaign.beacons import MAX_TICKS, PLACEMENTS, Placement, make_layout, scenario_for


def _roster_order() -> None:
    """The baseline: the chain's next hop in plain roster order, whatever was heard."""
    import coop_actors.behaviours.locate as chain

    plain = chain.next_hop
    chain.next_hop = lambda roster, me, visited, seers=(): plain(roster, me, visited)


def one(seed: int, index: int, p: Placement, vision: float) -> tuple[str, list[int], int | None, bool, list[int]]:
    """(placement, hops of r1's located events, ticks to its first, done, ticks of each) of one layout."""
    from coop_actors.audit import Transcript
    from coop_actors.campaign.inproc import run_inproc
    from protocol.messages import LocateRequest

    sc = scenario_for(make_layout(seed, index), p, vision, MAX_TICKS)
    tr = Transcript(sc, seed + index)
    s = run_inproc(sc, seed + index, tr)
    located = [e for e in s.events if e.kind == "located" and e.creature == "r1"]
    first = located[0].tick - 1 if located else None  # r1's retrieve goes out at tick 1
    done = any(t.creature == "r1" and t.status == "done" for t in s.tasks)
    # A locate starts with r1's first ask of a new request (a retry names its first attempt as its cause).
    starts = [m.tick for m in tr.rf if isinstance(m, LocateRequest) and m.sender == "r1" and m.cause is None]
    took = [e.tick - max(t for t in starts if t <= e.tick) for e in located if any(t <= e.tick for t in starts)]
    return f"{p.placement}{p.beacons}", [int(e.hops or 0) for e in located], first, done, took


def _table(title: str, results: list[tuple[str, list[int], int | None, bool, list[int]]]) -> None:
    print(
        f"{title}\n{'placement':<10} {'first hops':>10} {'mean hops':>9} {'to first':>8} {'mean ticks':>10} {'done':>7}"
    )
    names = list(dict.fromkeys(r[0] for r in results))
    for name in [*names, "all"]:
        rows = [r for r in results if name in (r[0], "all")]
        hops = [h for r in rows for h in r[1]]
        first_hops = [r[1][0] for r in rows if r[1]]
        ticks = [r[2] for r in rows if r[2] is not None]
        took = [x for r in rows for x in r[4]]
        done = sum(r[3] for r in rows)
        print(
            f"{name:<10} {statistics.median(first_hops) if first_hops else '-':>10} "
            f"{statistics.mean(hops) if hops else 0:>9.2f} {statistics.median(ticks) if ticks else '-':>8} "
            f"{statistics.mean(took) if took else 0:>10.2f} {done:>3}/{len(rows):<3}"
        )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--layouts", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--vision", type=float, default=700.0)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    jobs = [(args.seed, i, p, args.vision) for p in PLACEMENTS for i in range(args.layouts)]
    t0 = time.perf_counter()
    runs = {}
    for order, init in (("roster order (baseline)", _roster_order), ("seers first", None)):
        with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn"), initializer=init) as pool:
            runs[order] = list(pool.map(one, *zip(*jobs, strict=True), chunksize=4))
    took = time.perf_counter() - t0
    for order, results in runs.items():
        _table(order, results)
    print(f"({2 * len(jobs)} runs, {took:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
