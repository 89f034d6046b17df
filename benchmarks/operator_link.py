"""The operator's link: how much a co-op gets done when its controller reaches it only every so often.

``python benchmarks/operator_link.py [--every 0,50,100,200,400,800] [--seeds 1..5] [--tasks 12] [--workers N]``
runs, in process, the paper scenario's co-op with a stream of work: every 100 ticks the operator sends the
next retriever (r1, r2, r3 in turn) for the next object, while the world moves one object every 150 ticks
(the experiment's, not the link's: moves go through at once). The scenario's `operator.every` holds the
commands until the link's next window. It prints, per interval, the tasks done of those sent, those
superseded (a newer command reached the same creature in the same window), and the median ticks from
sending a command to its task being done.

The paper's controller sends "high-level commands (but only every 40 minutes or so)", and the creatures
"succeed ... but only for a time by themselves": between windows they finish what they were told, then wait.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from typing import Any

import msgspec

from coop_actors.campaign.stats import wilson
from coop_actors.scenarios import resolve_scenario
from protocol.notation import parse_seeds
from protocol.scenario import OperatorLink, parse_scenario

SEND_EVERY = 100
MOVE_EVERY = 150
RETRIEVERS = ("r1", "r2", "r3")
TAIL = 600  # ticks after the last command for the last task to finish


def scenario_data(every: int, tasks: int, seed: int) -> dict[str, Any]:
    """The paper scenario with a stream of retrieves, moves of its objects, and the operator's link."""
    data: dict[str, Any] = msgspec.to_builtins(resolve_scenario("paper"))
    names = [o["name"] for o in data["objects"]]
    rng = random.Random(f"operator-link:{seed}")
    commands: list[dict[str, Any]] = []
    for k in range(tasks):
        tick = 1 + SEND_EVERY * k
        commands.append({"tick": tick, "cmd": "retrieve", "creature": RETRIEVERS[k % 3], "object": names[k % 6]})
    end = 1 + SEND_EVERY * (tasks - 1) + TAIL
    for k, tick in enumerate(range(MOVE_EVERY // 3, end - TAIL, MOVE_EVERY)):
        r, a = 280 * math.sqrt(rng.random()), rng.uniform(0, 2 * math.pi)
        x, y = r * math.cos(a), r * math.sin(a)
        commands.append({"tick": tick, "cmd": "move-object", "object": names[(k * 5) % 6], "x": x, "y": y})
    data.update(commands=sorted(commands, key=lambda c: c["tick"]), max_ticks=end, operator={"every": every})
    data["name"] = f"paper-link-{every}"
    return data


def one(every: int, tasks: int, seed: int) -> tuple[int, int, int, int, list[int]]:
    """(every, seed, done, superseded, ticks from send to done of each done task) of one run."""
    from coop_actors.campaign.inproc import run_inproc

    sc = parse_scenario(scenario_data(every, tasks, seed))
    s = run_inproc(sc, seed)
    link = OperatorLink(every=every)
    sent = {r: [c.tick for c in sc.commands if c.cmd == "retrieve" and c.creature == r] for r in RETRIEVERS}
    lat: list[int] = []
    done = superseded = 0
    for r in RETRIEVERS:
        results = [t for t in s.tasks if t.creature == r]
        for t, at in zip(results, sent[r], strict=False):
            if t.status == "done":
                done += 1
                lat.append(link.due(at) - at + t.ticks)
            elif t.reason == "superseded":
                superseded += 1
    return every, seed, done, superseded, lat


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--every", default="0,50,100,200,400,800", help="link intervals in ticks, comma-separated")
    ap.add_argument("--seeds", default="1..5")
    ap.add_argument("--tasks", type=int, default=12)
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args(argv)
    intervals = [int(e) for e in args.every.split(",")]
    seeds = parse_seeds(args.seeds)
    jobs = [(e, args.tasks, s) for e in intervals for s in seeds]
    t0 = time.perf_counter()
    with ProcessPoolExecutor(args.workers, mp_context=get_context("spawn")) as pool:
        results = list(pool.map(one, *zip(*jobs, strict=True)))
    took = time.perf_counter() - t0
    print(f"{'every':>5}  {'done of sent':<24} {'superseded':>10}  {'median send-to-done':>19}")
    for e in intervals:
        rows = [r for r in results if r[0] == e]
        sent = args.tasks * len(rows)
        done, sup = sum(r[2] for r in rows), sum(r[3] for r in rows)
        lo, hi = wilson(done, sent)
        lat = [x for r in rows for x in r[4]]
        med = f"{statistics.median(lat):.0f}" if lat else "-"
        print(f"{e:>5}  {done:>3}/{sent:<3} {done / sent:.2f} [{lo:.2f}, {hi:.2f}] {sup:>10}  {med:>19}")
    print(f"({len(results)} runs, {took:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
