"""Benchmark: lockstep throughput of real fleets beside the raw Zenoh round trip, in one run.

Figures are medians over repeats; the machine is shared, so ratios matter more than
absolute numbers.
"""

# Run: python benchmarks/bench_fleet.py [--sizes 5,20,50] [--ticks N] [--repeat 3] [--bus router,peer,world] [--json]
#        (or `make bench`); --help lists the rest.

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import sys
import tempfile
from pathlib import Path
from typing import Any, cast

import msgspec
from fleet_figures import carried, cpu_per_tick, everywhere_row, everywhere_text, heard, pss_of
from floor import FLOOR_TRANSPORT, FLOOR_VIA, floor_options, floor_run, options_table
from round_trip import PING_TIMEOUT_S, round_trip

from coop_actors.launcher import ZENOH_RUNTIME, BusProfile, RunConfig, launch, new_run_id
from coop_actors.process import RF_EVERYWHERE_ENV
from coop_actors.roles import LOOP_ENV
from coop_actors.spawners import SpawnMode
from protocol.notation import parse_radio
from protocol.scenario import CHIRP_EVERY, parse_scenario
from protocol.summary import RunSummary
from protocol.transport import PHASES_ENV, tick_breakdown

__all__ = ["fleet_run", "main", "round_trip", "swarm_scenario"]


def swarm_scenario(
    n: int, max_ticks: int, radius: float = 0.0, chirp_every: int = CHIRP_EVERY, radio: str | None = None
) -> dict[str, Any]:
    """A work area with n wanderers on a ring, big enough that they rarely touch, each chirping every few ticks.

    radio (a --radio spec) gives the RF medium a range, so each chirp reaches only the neighbours within it.
    """
    import math

    radius = radius or max(300.0, 60.0 * math.sqrt(n) * 3)
    creatures = []
    for i in range(n):
        a = 2 * math.pi * i / n
        r = radius * (0.3 + 0.5 * (i % 3) / 2)
        creatures.append(
            {
                "name": f"w{i + 1}",
                "kind": "wanderer",
                "x": round(r * math.cos(a), 1),
                "y": round(r * math.sin(a), 1),
                "heading": round(math.degrees(a)) % 360,
                "chirp_every": chirp_every,
            }
        )
    data: dict[str, Any] = {"name": f"swarm{n}", "radius": radius, "max_ticks": max_ticks, "creatures": creatures}
    if radio:
        data["faults"] = {"radio": msgspec.to_builtins(parse_radio(radio))}
    return data


# ---------------------------------------------------------------- fleets


def fleet_run(
    n: int,
    ticks: int,
    bus: str = "world",
    spawn: str = "fork",
    chirp_every: int = CHIRP_EVERY,
    radio: str | None = None,
) -> RunSummary:
    """Run a swarm of n wanderer processes for `ticks` lockstep ticks and return its summary."""
    sc = parse_scenario(swarm_scenario(n, ticks, chirp_every=chirp_every, radio=radio))
    cfg = RunConfig(
        scenario=sc,
        seed=1,
        run_id=new_run_id(sc.name, 1),
        argv=[],
        bus=cast("BusProfile", bus),
        spawn=cast("SpawnMode", spawn),
        audit=False,  # the bus and its processes alone, as the zero-work floor it is set beside
    )
    return asyncio.run(launch(cfg))


def _phases(n: int, ticks: int = 2000) -> dict[str, float]:
    """One fleet run with every process marking its tick phases, reduced to medians."""
    with tempfile.TemporaryDirectory(prefix="coop-phases-") as d:
        os.environ[PHASES_ENV] = d
        try:
            fleet_run(n, ticks)
        finally:
            del os.environ[PHASES_ENV]
        return tick_breakdown(Path(d))


def _startup(n: int, repeat: int) -> dict[str, Any]:
    """Launch to first tick of an n-creature fleet, forked from the fork server beside one exec per process."""
    out: dict[str, Any] = {"creatures": n, "processes": n + 2}
    for spawn in ("fork", "exec"):
        xs = [fleet_run(n, 50, spawn=spawn).timing.startup_s or 0.0 for _ in range(repeat)]
        out[spawn] = {"median_s": round(statistics.median(xs), 3), "runs": xs}
    out["exec_over_fork"] = round(out["exec"]["median_s"] / max(1e-9, out["fork"]["median_s"]), 2)
    return out


def _floor(n: int, ticks: int, repeat: int, bus: str = "router") -> dict[str, Any]:
    """The zero-work lockstep of n processes over bus's hops, both hand-offs, medians over repeats."""
    out: dict[str, Any] = {"creatures": n, "ticks": ticks, "bus": bus}
    for mode in ("loop", "thread"):
        runs = [floor_run(n, ticks, mode, transport=FLOOR_TRANSPORT[bus], loop_impl="uvloop") for _ in range(repeat)]
        tps = [r["ticks_per_s"] for r in runs]
        out[mode] = {
            "ticks_per_s": round(statistics.median(tps), 1),
            "runs": tps,
            "repeats": sum(r["repeats"] for r in runs),  # ticks re-sent after an answer went missing
        }
    return out


def _bench(args: argparse.Namespace) -> int:
    # With --json, stdout holds the JSON document alone: the human lines go to stderr.
    stream = sys.stderr if args.json else sys.stdout

    def say(line: str) -> None:
        print(line, file=stream, flush=True)

    # The round trip is measured with the same Zenoh runtime the fleets get (children inherit it).
    os.environ.setdefault("ZENOH_RUNTIME", ZENOH_RUNTIME)
    sizes = [int(x) for x in args.sizes.split(",")]
    out: dict[str, Any] = {"round_trip": {}, "fleets": []}
    for mode in ("peer", "router"):
        probes = [round_trip(mode, args.rt_count) for _ in range(args.repeat)]
        rts = [p["median_us"] for p in probes]
        lost = int(sum(p["timeouts"] for p in probes))
        out["round_trip"][mode] = {
            "median_us": round(statistics.median(rts), 1),
            "runs": [round(x, 1) for x in rts],
            "timeouts": lost,
        }
        say(
            f"zenoh round trip {mode:>6}: median {statistics.median(rts):8.1f} us over {args.repeat} x {args.rt_count}"
            f" ({lost} pings unanswered in {PING_TIMEOUT_S:g} s, counted at the timeout)",
        )
    first = _startup(sizes[0], args.repeat)
    out["startup"] = first
    say(
        f"launch to first tick, {first['processes']} processes: {first['fork']['median_s']} s forked from the fork"
        f" server, {first['exec']['median_s']} s with one exec each ({first['exec_over_fork']}x)",
    )
    if args.phases:
        parts = _phases(sizes[0])
        out["tick_phases"] = parts
        say(
            f"where a tick of {sizes[0]} creatures goes (median us over {int(parts.get('ticks', 0))} ticks):"
            f" world publishes {parts.get('world_publish_us')}, first creature has it after"
            f" {parts.get('to_first_creature_us')}, the last after {parts.get('to_last_creature_us')};"
            f" a creature works {parts.get('creature_work_us')}; the world has the last act"
            f" {parts.get('last_act_to_world_us')} after it is sent and steps for {parts.get('world_step_us')};"
            f" period {parts.get('period_us')}",
        )
    if args.options:
        out["options"] = floor_options(sizes, args.ticks or 600, args.repeat)
        for row in out["options"]:
            say(
                f"zero-work lockstep of {row['creatures']:>3} processes, {row['option']:<21}: {row['ticks_per_s']:8.1f}"
                f" ticks/s ({row['over_tcp_asyncio']:.2f}x tcp + asyncio, {row['over_tcp_uvloop']:.2f}x tcp + uvloop;"
                f" runs {row['spread'][0]}-{row['spread'][1]}), answers a tick {row['answers_per_tick']}, CPU a tick:"
                f" driver {row['driver_cpu_us_per_tick']} us, router {row['router_cpu_us_per_tick']} us,"
                f" ticks re-sent {row['repeats']}"
                + (f", processes short of a full mesh {row['unmeshed']}" if row["unmeshed"] is not None else "")
            )
        say(f"zero-work lockstep, ticks/s (x tcp + uvloop; range of {args.repeat} runs, alternating):")
        for line in options_table(out["options"]):
            say(line)
    buses = args.bus.split(",")
    out["floors"] = []
    for n, bus in [(n, b) for n in sizes for b in buses if b != "peer" or n <= args.peer_max]:
        rt = out["round_trip"]["peer" if bus == "peer" else "router"]["median_us"]
        ticks = args.ticks if args.ticks else max(300, 3000 // max(1, n // 5))
        if args.floor and not any(f["creatures"] == n and f["bus"] == bus for f in out["floors"]):
            floor = _floor(n, ticks, args.repeat, bus)
            out["floors"].append(floor)
            say(
                f"zero-work lockstep of {n:>3} processes via {FLOOR_VIA[bus]}:"
                f" {floor['loop']['ticks_per_s']:8.1f} ticks/s"
                f" handing each sample to the event loop, uvloop (as every creature and the world do),"
                f" {floor['thread']['ticks_per_s']:8.1f} ticks/s answering on Zenoh's callback thread"
                f" (ticks re-sent for a missing answer: {floor['loop']['repeats'] + floor['thread']['repeats']})",
            )
        runs: list[RunSummary] = []
        everywhere: list[RunSummary] = []  # with a range: the same fleet with every message carried to every creature
        for _ in range(args.repeat):
            runs.append(fleet_run(n, ticks, bus, chirp_every=args.chirp_every, radio=args.radio))
            if args.radio:
                os.environ[RF_EVERYWHERE_ENV] = "1"
                try:
                    everywhere.append(fleet_run(n, ticks, bus, chirp_every=args.chirp_every, radio=args.radio))
                finally:
                    del os.environ[RF_EVERYWHERE_ENV]
        plain: list[float] = []
        if args.options:
            # The same fleet on asyncio's own loop, beside the default uvloop.
            os.environ[LOOP_ENV] = "asyncio"
            try:
                plain = [
                    fleet_run(n, ticks, bus, chirp_every=args.chirp_every, radio=args.radio).timing.ticks_per_s or 0.0
                    for _ in range(args.repeat)
                ]
            finally:
                del os.environ[LOOP_ENV]
        tps = [r.timing.ticks_per_s or 0.0 for r in runs]
        start = [r.timing.startup_s or 0.0 for r in runs]
        rss = [kb for r in runs for kb in r.peak_rss_kb.values()]
        missed = sum(c.missed_ticks for r in runs for c in r.counters.values())
        rf_per_tick = statistics.median(
            sum(c.rf_delivered for c in r.counters.values()) / max(1, r.ticks) for r in runs
        )
        # Bytes: what the creatures' radios sent, and what the bus carried to them: the messages each creature
        # heard (rf_heard, counted by its loop; with a range only those sent in range reach it) at the mean size.
        sent_b = statistics.median(sum(c.rf_bytes for c in r.counters.values()) / max(1, r.ticks) for r in runs)
        carried_b = carried(runs)
        heard_n = heard(runs)
        cpu = cpu_per_tick(runs)
        med = statistics.median(tps)
        period_us = 1e6 / med if med else float("inf")
        # Each profile's fleets against the floor of the same hops.
        floor_tps = next(
            (f["loop"]["ticks_per_s"] for f in out["floors"] if f["creatures"] == n and f["bus"] == bus), None
        )
        row = {
            "creatures": n,
            "bus": bus,
            "ticks": ticks,
            "ticks_per_s": round(med, 1),
            "runs_ticks_per_s": tps,
            "tick_period_us": round(period_us, 1),
            "period_over_round_trip": round(period_us / rt, 2),
            "startup_s": round(statistics.median(start), 3),
            "peak_rss_mb_max": round(max(rss) / 1024, 1) if rss else None,
            "peak_rss_mb_median": round(statistics.median(rss) / 1024, 1) if rss else None,
            "pss_mb_median": round(statistics.median(pss) / 1024, 1) if (pss := pss_of(runs)) else None,
            "missed_ticks": missed,
            "rf_deliveries_per_tick": round(rf_per_tick, 1),
            "rf_bytes_sent_per_tick": round(sent_b, 1),
            "rf_bytes_carried_per_tick": round(carried_b, 1),
            "rf_heard_per_tick": round(heard_n, 1),
            "cpu_us_per_tick_per_process": round(statistics.median(cpu), 1) if cpu else None,
            "radio": args.radio,
            "ticks_per_s_on_asyncio": round(statistics.median(plain), 1) if plain else None,
            "of_zero_work_floor": round(med / floor_tps, 2) if floor_tps else None,
        }
        if everywhere:
            row["rf_everywhere"] = everywhere_row(runs, everywhere)
        out["fleets"].append(row)
        say(
            f"fleet of {n:>3} creature processes, {bus:>6} bus: {med:8.1f} ticks/s (period {period_us:7.0f} us ="
            f" {row['period_over_round_trip']}x the {'peer' if bus == 'peer' else 'router'} round trip),"
            f" first tick {row['startup_s']} s after launch"
            f" ({n + (1 if bus == 'world' else 2)} processes), peak RSS per creature {row['peak_rss_mb_median']} MB"
            f" median / {row['peak_rss_mb_max']} MB max (PSS {row['pss_mb_median']} MB median),"
            f" RF deliveries per tick {row['rf_deliveries_per_tick']}"
            f" ({row['rf_bytes_sent_per_tick']:.0f} B sent; {row['rf_heard_per_tick']} messages heard,"
            f" {row['rf_bytes_carried_per_tick']:.0f} B carried),"
            f" CPU per tick per creature {row['cpu_us_per_tick_per_process']} us,"
            f" missed ticks {missed}"
            + (f", {row['of_zero_work_floor']:.0%} of the zero-work floor" if floor_tps else "")
            + (f"; on asyncio's own loop {row['ticks_per_s_on_asyncio']} ticks/s" if plain else "")
            + (f"; {everywhere_text(row['rf_everywhere'])}" if everywhere else ""),
        )
    if args.json:
        print(json.dumps(out))
    if args.out:
        Path(args.out).write_text(json.dumps(out, indent=1))
    return 0


def main(argv: list[str] | None = None) -> int:
    """Parse the options and print every row of the benchmark."""
    p = argparse.ArgumentParser(
        prog="bench_fleet.py", description="measure lockstep throughput beside the raw Zenoh round trip"
    )
    p.add_argument("--sizes", default="5,20,50", help="fleet sizes (creature processes)")
    p.add_argument("--ticks", type=int, default=0, help="ticks per fleet run (default: by size)")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--rt-count", type=int, default=2000)
    p.add_argument("--bus", default="world,router,peer", help="bus profiles to measure fleets on")
    p.add_argument(
        "--chirp-every",
        type=int,
        default=CHIRP_EVERY,
        help="each wanderer's ticks between RF chirps (0: the lockstep alone)",
    )
    p.add_argument("--no-phases", dest="phases", action="store_false", help="skip the run that shows where a tick goes")
    p.add_argument(
        "--no-floor", dest="floor", action="store_false", help="skip the zero-work lockstep beside each fleet size"
    )
    p.add_argument("--peer-max", type=int, default=20, help="largest fleet measured on the peer profile (a full mesh)")
    p.add_argument("--radio", default=None, metavar="SPEC", help="give the swarm's radio a range (coop run --radio)")
    p.add_argument(
        "--options",
        action="store_true",
        help="also measure the zero-work floor under each option side by side (tcp or a unix socket to the router,"
        " asyncio or uvloop, express or batched puts, one hop as peers or with the driver as the router)",
    )
    p.add_argument("--json", action="store_true")
    p.add_argument("--out", default=None)
    return _bench(p.parse_args(argv))


if __name__ == "__main__":
    raise SystemExit(main())
