"""Benchmark: write a synthetic trace of a 10,000-tick, 50-creature run, then time `info` and `lost` on it."""

# Run: python benchmarks/bench_trace.py [--ticks N] [--creatures N] [--out PATH] [--reuse]
# Prints the file size, the write time and the median of 3 runs of each verb (in-process and as `coop trace`).

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import msgspec

from coop_actors.trace.explain import why
from coop_actors.trace.foxglove import SceneBuilder
from coop_actors.trace.lost import lost
from coop_actors.trace.query import info
from coop_actors.trace.reader import TraceReader
from coop_actors.trace.writer import TraceWriter
from protocol.faults import FaultPlan

# The synthetic run is a test fixture: it lives with the tests, which pytest puts on its path and this script does here.
sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from helpers.synthetic import SynthOptions, synthetic_messages, synthetic_scenario


def write_trace(path: str, ticks: int, creatures: int, loss: float) -> dict[str, float]:
    """Write the synthetic run to path; returns counts and timings."""
    wanderers, beacons = creatures // 5, creatures // 5
    opts = SynthOptions(
        run_id="bench-1-000000",
        ticks=ticks,
        wanderers=wanderers,
        beacons=beacons,
        retrievers=creatures - wanderers - beacons,
        objects=20,
        radius=2000,
        faults=FaultPlan(loss=loss),
    )
    sc = synthetic_scenario(opts)
    t0 = time.perf_counter()
    kinds: dict[str, str] = {c.name: c.kind for c in sc.creatures}
    arms = {c.name: c.arm_length for c in sc.creatures}
    w = TraceWriter(path, scenes=SceneBuilder(kinds, arms))
    w.write_run(opts.run_id, opts.seed, sc.name, msgspec.json.encode(sc).decode())
    n = 0
    for msg in synthetic_messages(opts):
        w.add(msg)
        n += 1
    w.finish()
    dt = time.perf_counter() - t0
    return {"messages": n, "write_s": dt}


def median_of_3(fn: Callable[[], None]) -> tuple[float, float]:
    """Median wall and CPU seconds of three calls (CPU counts this process and its finished children)."""
    walls, cpus = [], []
    for _ in range(3):
        c0 = _cpu()
        t0 = time.perf_counter()
        fn()
        walls.append(time.perf_counter() - t0)
        cpus.append(_cpu() - c0)
    return statistics.median(walls), statistics.median(cpus)


def _cpu() -> float:
    # On a shared machine wall time swings with the neighbours' load; CPU time says what the reading costs.
    me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime


def _in_process(path: str, verb: str, **kw: object) -> None:
    with TraceReader(path) as r:
        if verb == "info":
            info(r, **kw)  # type: ignore[arg-type]
        elif verb == "lost":
            lost(r)
        else:
            why(r, "r1")


def _cli(path: str, *argv: str) -> None:
    subprocess.run(
        [sys.executable, "-m", "coop_actors.trace", "trace", *argv[:1], path, *argv[1:], "--json"],
        check=True,
        stdout=subprocess.DEVNULL,
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--ticks", type=int, default=10_000)
    ap.add_argument("--creatures", type=int, default=50)
    ap.add_argument("--loss", type=float, default=0.3)
    ap.add_argument("--out", default=None, help="keep the trace here")
    ap.add_argument("--reuse", action="store_true", help="time an existing --out file instead of writing it")
    args = ap.parse_args()
    path = args.out or os.path.join(tempfile.mkdtemp(prefix="bench-trace-"), "bench.mcap")
    if not (args.reuse and Path(path).exists()):
        w = write_trace(path, args.ticks, args.creatures, args.loss)
        print(
            f"wrote {w['messages']:,} messages ({args.ticks} ticks, {args.creatures} creatures) "
            f"in {w['write_s']:.1f} s "
            f"= {w['messages'] / w['write_s']:,.0f} messages/s",
            flush=True,
        )
    size = Path(path).stat().st_size
    print(f"file {path}: {size / 2**20:.1f} MiB")
    rows = [
        ("info (recorder totals)", lambda: _in_process(path, "info")),
        ("info --scan (every message)", lambda: _in_process(path, "info", scan=True)),
        ("lost", lambda: _in_process(path, "lost")),
        ("why r1", lambda: _in_process(path, "why")),
        ("coop trace info (process)", lambda: _cli(path, "info")),
        ("coop trace lost (process)", lambda: _cli(path, "lost")),
    ]
    for name, fn in rows:
        wall, cpu = median_of_3(fn)
        print(f"{name:<30} median of 3: {wall:6.2f} s wall, {cpu:6.2f} s CPU", flush=True)
    if not args.out:
        os.unlink(path)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
