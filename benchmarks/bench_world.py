"""Benchmark: what the world's pure tick costs per creature as a swarm grows (step, every observation, radio links).

Each size runs the same swarm of wanderers (benchmarks/bench_fleet.py's layout) for a number of ticks with
every wanderer heading outward at speed 5, in this process, with no bus. It prints, per size, the median
milliseconds of the physics step, of building every creature's observation, and of the radio's links
(with --radio), and each per creature, so that growth beyond linear shows as a rising per-creature cost.
Beside each size, the same ticks with the spatial index off (every pair tested, as before the index):
the states are compared, so the index is shown to change the cost and nothing else.
"""

# Run: python benchmarks/bench_world.py [--sizes 5,50,100,200] [--ticks 50] [--radio 300:200] [--json]

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from typing import Any

import msgspec
from bench_fleet import swarm_scenario

from protocol.messages import Act
from protocol.notation import parse_radio
from protocol.scenario import parse_scenario
from world_service import checkers, encounters, geometry, physics
from world_service.checkers import SCALAR_PAIRS
from world_service.frames import links_of
from world_service.geometry import SCALAR_BODIES, SPATIAL_FROM
from world_service.physics import step
from world_service.sensing import observe
from world_service.state import initial_state

__all__ = ["measure"]


_PLAIN = (encounters, physics)  # the modules whose small sizes run in plain Python (SCALAR_BODIES)


def measure(n: int, ticks: int, radio: str | None, index: bool = True, plain: bool = True) -> dict[str, Any]:
    """Median ms per tick of the step, the observations, the links and the safety checks for a swarm of n.

    index off: every pair tested; plain off: numpy at every size, as before the plain-Python paths.
    """
    geometry.SPATIAL_FROM = SPATIAL_FROM if index else sys.maxsize
    for m in _PLAIN:
        m.SCALAR_BODIES = SCALAR_BODIES if plain else -1  # type: ignore[attr-defined]
    checkers.SCALAR_PAIRS = SCALAR_PAIRS if plain else -1
    try:
        return _measure(n, ticks, radio)
    finally:
        geometry.SPATIAL_FROM = SPATIAL_FROM
        for m in _PLAIN:
            m.SCALAR_BODIES = SCALAR_BODIES  # type: ignore[attr-defined]
        checkers.SCALAR_PAIRS = SCALAR_PAIRS


def _measure(n: int, ticks: int, radio: str | None) -> dict[str, Any]:
    sc = parse_scenario(swarm_scenario(n, ticks, radio=radio))
    state = initial_state(sc)
    names = [b.name for b in state.bodies]
    r = parse_radio(radio) if radio else sc.faults.radio
    step_ms: list[float] = []
    obs_ms: list[float] = []
    link_ms: list[float] = []
    check_ms: list[float] = []
    for t in range(1, ticks + 1):
        acts = {
            b.name: Act(run="b", sender=b.name, inc=1, seq=t, tick=t, heading=round(b.heading), speed=5)
            for b in state.bodies
        }
        t0 = time.perf_counter()
        state, _ = step(state, acts)
        t1 = time.perf_counter()
        for name in names:
            observe(state, name, run="b", tick=t)
        t2 = time.perf_counter()
        links_of(r, state, names)
        t3 = time.perf_counter()
        checkers.safety_violations(state)
        t4 = time.perf_counter()
        step_ms.append((t1 - t0) * 1e3)
        obs_ms.append((t2 - t1) * 1e3)
        link_ms.append((t3 - t2) * 1e3)
        check_ms.append((t4 - t3) * 1e3)
    row: dict[str, Any] = {
        "creatures": n,
        "final_state": hash(msgspec.msgpack.encode(state)),
        "step_ms": round(statistics.median(step_ms), 3),
        "observations_ms": round(statistics.median(obs_ms), 3),
        "links_ms": round(statistics.median(link_ms), 3),
        "checks_ms": round(statistics.median(check_ms), 3),
    }
    for k in ("step_ms", "observations_ms", "links_ms", "checks_ms"):
        row[k.replace("_ms", "_us_per_creature")] = round(row[k] * 1e3 / n, 1)
    return row


def main(argv: list[str] | None = None) -> int:
    """Measure every size and print one line each (or one JSON document)."""
    p = argparse.ArgumentParser(prog="bench_world.py", description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="5,50,100,200")
    p.add_argument("--ticks", type=int, default=50)
    p.add_argument("--radio", default=None, metavar="SPEC", help="also time the radio's links (coop run --radio)")
    p.add_argument("--json", action="store_true")
    args = p.parse_args(argv)
    rows = []
    for n in (int(x) for x in args.sizes.split(",")):
        row = measure(n, args.ticks, args.radio)
        base = measure(n, args.ticks, args.radio, index=False)
        vector = measure(n, args.ticks, args.radio, plain=False)
        final = row.pop("final_state")
        same = final == base.pop("final_state") == vector.pop("final_state")
        row |= {"every_pair": base, "numpy_always": vector, "same_states": same}
        rows.append(row)
        line = (
            f"{n:>4} creatures: step {row['step_ms']:.2f} ms ({row['step_us_per_creature']} us each), observations"
            f" {row['observations_ms']:.2f} ms ({row['observations_us_per_creature']} us each), radio links"
            f" {row['links_ms']:.2f} ms ({row['links_us_per_creature']} us each); every pair tested instead:"
            f" step {base['step_us_per_creature']} us, observations {base['observations_us_per_creature']} us each;"
            f" numpy at this size too: step {vector['step_us_per_creature']} us, observations"
            f" {vector['observations_us_per_creature']} us, checks {vector['checks_us_per_creature']} us each"
            f" (plain: checks {row['checks_us_per_creature']} us); same states: {same}"
        )
        print(line, file=sys.stderr if args.json else sys.stdout, flush=True)
    if args.json:
        print(json.dumps({"radio": args.radio, "ticks": args.ticks, "sizes": rows}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
