"""``coop faults``: campaigns, and its verbs ``replay``, ``shrink`` and ``beacons`` (heavy modules load per verb).

``coop cluster`` (a Dask cluster on this machine, for ``coop faults --cluster``) is registered here too.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from typing import Any

from coop_actors.exits import CoopParser
from protocol.notation import FAULT_GRAMMAR
from protocol.robot_notation import ROBOT_GRAMMAR

__all__ = ["FAULTS_COMMANDS", "add_faults_parsers", "campaign_parser"]

VERBS = ("replay", "shrink", "beacons", "maps", "coverage")

CAMPAIGN_EPILOG = f"""{FAULT_GRAMMAR}

{ROBOT_GRAMMAR}

The grid is loss x latency x dup x reorder (each a comma list; default: the scenario's own), every point
with the same partitions, kills and per-kind faults (--kind), every point run with every seed. Each run is
a full fleet (`coop run`), with its own run id and router port. Results go to DIR/results.jsonl, one line
per finished run, synced as it finishes; --resume skips runs whose key (scenario, faults, seed, tick
limit) is already there. At the end: a table, DIR/summary.csv and PNG plots. Exit 0 when no run is a
bug; 3 when any run is a bug (a checker's violation, or a task failing in a fair setting); 1 when the
campaign was interrupted; 2 for bad arguments.

other verbs:
  coop faults replay DIR RUN     rerun one recorded run (RUN: its key, or its 0-based line in results.jsonl)
                                 and compare trace digests (exit 0 when they match, 1 when they differ,
                                 3 when the rerun has checker violations)
  coop faults shrink DIR RUN     remove faults from a failing run while it still fails; print the smallest
                                 reproduction command
  coop faults beacons [...]      the paper's beacon-placement experiment (coop faults beacons --help)
  coop faults maps [...]         the paper's future work: space maps against the reactive co-op (--help)

on a Dask cluster (pip install '.[cluster]'; deploy/cluster.md):
  --cluster tcp://HOST:PORT submits each run as a task to that scheduler: one real fleet on a worker, its
  trace sent back as bytes to DIR/traces. A run whose worker dies is rerun on another; one that loses its
  worker on every try is recorded as an error. Each worker runs one fleet per thread at a time, or N with
  --fleets-per-worker N. `coop cluster local --workers N` starts a scheduler and workers on this machine.
  replay and shrink take --cluster too.
"""

CLUSTER_HELP = "run on a Dask scheduler, tcp://HOST:PORT: each run a task (default: a local pool)"


def campaign_parser() -> argparse.ArgumentParser:
    """The parser of ``coop faults SCENARIO ...``."""
    p = CoopParser(
        prog="coop faults",
        description="Fault-injection campaign: a grid of fault settings x seeds, each a real fleet, every run checked.",
        epilog=CAMPAIGN_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("scenario", help="built-in name or path to a TOML file")
    p.add_argument("--seeds", default="1..10", help="seeds: 1..100, 1,5,9 or 1..3,10 (default 1..10)")
    p.add_argument("--loss", default=None, help="comma list of RF loss probabilities, e.g. 0,0.1,0.2,0.4")
    p.add_argument("--latency", default=None, help="comma list of latencies in ticks, e.g. 1,1..3,2..8")
    p.add_argument("--dup", default=None, help="comma list of RF duplication probabilities")
    p.add_argument(
        "--reorder", default=None, help="comma list of RF reorder probabilities (a message held back, later ones first)"
    )
    p.add_argument(
        "--kind", action="append", default=None, metavar="SPEC", help="see fault specs; every run has it (repeatable)"
    )
    p.add_argument(
        "--robot",
        action="append",
        default=None,
        metavar="SPECS",
        help="one point of the robot-fault axis: ';'-separated robot specs, or none (repeatable: each is a value of"
        " the axis), e.g. --robot none --robot 'sonar_miss=0.1;r2:stall=0.02'",
    )
    p.add_argument("--partition", action="append", default=None, metavar="SPEC", help="see fault specs (repeatable)")
    p.add_argument("--kill", action="append", default=None, metavar="SPEC", help="see fault specs (repeatable)")
    p.add_argument("--max-ticks", type=int, default=None, help="tick limit of every run (default: the scenario's)")
    p.add_argument("--workers", type=int, default=None, help="fleets at once (default: one per core)")
    p.add_argument("--out", default="campaign-out", metavar="DIR", help="results folder (default campaign-out)")
    p.add_argument("--resume", action="store_true", help="skip runs already in DIR/results.jsonl")
    p.add_argument(
        "--no-trace", dest="trace", action="store_false", help="do not record an MCAP trace of every run in DIR/traces"
    )
    p.add_argument("--run-timeout", type=float, default=None, metavar="S", help="wall-clock limit of one run")
    p.add_argument("--json", action="store_true", help="print one JSON object per fault setting (table on stderr)")
    p.add_argument(
        "--secure",
        default=None,
        metavar="DIR",
        help="a `coop keys` folder: every run a secure fleet (mutual TLS, the router's access policy)",
    )
    p.add_argument(
        "--spawn", choices=("fork", "exec"), default="fork", help="how each fleet starts its processes (see coop run)"
    )
    p.add_argument(
        "--engine",
        choices=("fleet", "inproc"),
        default="fleet",
        help="each run a real fleet (default), or the same code in one process (same digest; no traces)",
    )
    p.add_argument("--cluster", default=None, metavar="ADDRESS", help=CLUSTER_HELP)
    p.add_argument(
        "--fleets-per-worker",
        type=int,
        default=None,
        metavar="N",
        help="with --cluster: fleets each worker runs at once (default: one per worker thread)",
    )
    return p


def _replay_parser() -> argparse.ArgumentParser:
    p = CoopParser(prog="coop faults replay", description="Rerun one recorded run and check its trace digest matches.")
    p.add_argument("dir", metavar="DIR")
    p.add_argument("run", metavar="RUN", help="run key, or 0-based line of DIR/results.jsonl")
    p.add_argument("--json", action="store_true")
    p.add_argument("--cluster", default=None, metavar="ADDRESS", help=CLUSTER_HELP)
    return p


def _shrink_parser() -> argparse.ArgumentParser:
    p = CoopParser(
        prog="coop faults shrink",
        description="Remove faults from a failing run's schedule while it still fails (a failed checker in common, or "
        "the same task failing for the same cause): whole fault kinds, then partitions, kills and per-kind faults one "
        "by one, then loss, dup and reorder towards 0. Prints the smallest reproduction command.",
    )
    p.add_argument("dir", metavar="DIR")
    p.add_argument("run", metavar="RUN", help="run key, or 0-based line of DIR/results.jsonl")
    p.add_argument("--max-runs", type=int, default=40, help="most candidate runs to try (default 40)")
    p.add_argument("--json", action="store_true")
    p.add_argument("--cluster", default=None, metavar="ADDRESS", help=CLUSTER_HELP)
    return p


def _beacons_parser() -> argparse.ArgumentParser:
    from coop_actors.campaign import beacons

    p = CoopParser(
        prog="coop faults beacons",
        description="The paper's experiment: retrieval success against the number and placement of beacons.",
        epilog=beacons.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--layouts", type=int, default=100, help="random layouts per placement (default 100)")
    p.add_argument("--seed", type=int, default=1, help="seed of the layouts (default 1)")
    p.add_argument("--workers", type=int, default=None, help="runs at once (default: one per core)")
    p.add_argument("--out", default="beacons-out", metavar="DIR", help="results folder (default beacons-out)")
    p.add_argument(
        "--vision-ranges",
        default=",".join(f"{v:g}" for v in beacons.VISION_SWEEP),
        metavar="R[,R...]",
        help="beacons' vision ranges, each run on every layout (default 300,500,700,900; the scenarios use 700)",
    )
    p.add_argument(
        "--max-ticks", type=int, default=beacons.MAX_TICKS, help=f"tick limit per retrieval ({beacons.MAX_TICKS})"
    )
    p.add_argument(
        "--radio",
        default=None,
        metavar="SPEC",
        help="RANGE[:CERTAIN][:linear|log][:walls=W]: give the radio a range, so a retriever reaches a beacon only "
        "within it or through the others (default: no range)",
    )
    p.add_argument(
        "--engine",
        choices=("inproc", "fleet"),
        default="inproc",
        help="inproc: the world's and the creatures' own loops in one process, lockstep as in a fleet (same "
        "digest; ~0.1 s a retrieval instead of ~3 s); fleet: every retrieval a real fleet",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object per placement")
    return p


def add_faults_parsers(sub: Any) -> None:
    """Register ``coop faults`` (its options are parsed per verb, so ``SCENARIO`` and verbs share one slot)."""
    p = sub.add_parser(
        "faults",
        help="fault-injection campaigns, replay, shrink, and the paper's beacon experiment",
        description=campaign_parser().format_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        usage="coop faults SCENARIO [options] | coop faults {replay,shrink,beacons,maps} ...",
    )
    p.add_argument("target", metavar="SCENARIO|VERB", help=argparse.SUPPRESS)
    p.add_argument("rest", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)
    _add_cluster_parser(sub)


CLUSTER_EPILOG = """Across hosts, start Dask's own two commands instead (deploy/cluster.md):
  on host A:       dask scheduler --host 10.0.0.1 --port 8786
  on each host B:  dask worker tcp://10.0.0.1:8786 --nthreads 2 --host 10.0.0.2 --no-nanny
  then anywhere:   coop faults paper --seeds 1..1000 --cluster tcp://10.0.0.1:8786 --out grid
"""


def _add_cluster_parser(sub: Any) -> None:
    """Register ``coop cluster local`` (a scheduler and workers on this machine)."""
    p = sub.add_parser(
        "cluster",
        help="a Dask cluster on this machine, for `coop faults --cluster`",
        description="Start a Dask scheduler and workers on this machine; Ctrl-C stops them.",
        epilog=CLUSTER_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    verbs = p.add_subparsers(dest="verb", required=True)
    local = verbs.add_parser("local", help="a scheduler and N workers on this machine, until Ctrl-C")
    local.add_argument("--workers", type=int, default=2, help="worker processes (default 2)")
    local.add_argument("--threads", type=int, default=1, help="threads of each worker: fleets at once (default 1)")
    local.add_argument("--host", default="127.0.0.1", help="address to listen on (default 127.0.0.1)")
    local.add_argument("--dashboard", action="store_true", help="serve Dask's dashboard (needs bokeh)")


def _maps_parser() -> argparse.ArgumentParser:
    from coop_actors.campaign import maps
    from coop_actors.campaign.map_runs import add_maps_options

    p = CoopParser(
        prog="coop faults maps",
        description="The paper's future work: the reactive co-op against space maps shared by broadcast.",
        epilog=maps.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_maps_options(p)
    return p


def _maps(ns: argparse.Namespace) -> int:
    from coop_actors.campaign.map_runs import maps_command

    return maps_command(ns)


def _coverage_parser() -> argparse.ArgumentParser:
    from coop_actors.campaign.coverage import add_coverage_options

    p = CoopParser(
        prog="coop faults coverage",
        description="A built-in grid over six campaigns that walks every Table 2 row, protocol step and robot fault;"
        " prints what each walked and how often (DIR/coverage.csv).",
    )
    add_coverage_options(p)
    return p


def _coverage_grid(ns: argparse.Namespace) -> int:
    from coop_actors.campaign.coverage_grid import run_coverage_grid

    return run_coverage_grid(ns)


def _faults(args: argparse.Namespace) -> int:
    import coop_actors.campaign.commands as commands

    handlers: dict[str, tuple[Callable[[], argparse.ArgumentParser], Callable[[argparse.Namespace], int]]] = {
        "replay": (_replay_parser, commands.replay),
        "shrink": (_shrink_parser, commands.shrink),
        "beacons": (_beacons_parser, commands.beacons),
        "maps": (_maps_parser, _maps),
        "coverage": (_coverage_parser, _coverage_grid),
    }
    if args.target in handlers:
        make, run = handlers[args.target]
        return run(make().parse_args(args.rest))
    ns = campaign_parser().parse_args([args.target, *args.rest])
    return commands.campaign(ns)


def _cluster(args: argparse.Namespace) -> int:
    from coop_actors.campaign.cluster_cli import CLUSTER_COMMANDS

    return CLUSTER_COMMANDS["cluster"](args)


FAULTS_COMMANDS = {"faults": _faults, "cluster": _cluster}
