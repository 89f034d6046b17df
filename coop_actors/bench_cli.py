"""``coop bench [WHICH] [OPTIONS]``: run one of the source checkout's benchmarks (``benchmarks/bench_WHICH.py``).

The benchmarks live beside the packages, not in them (they open Zenoh sessions of their own, measure
floors and baselines, and are not part of the installed surface), so ``coop bench`` finds them in the
checkout the package was installed from in development mode, as ``make test`` and ``make bench`` do.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path
from typing import Any

from protocol.errors import ScenarioError

__all__ = ["BENCHMARKS", "BENCH_COMMANDS", "add_bench_parser"]

BENCHMARKS = {
    "fleet": "fleets of 5 to 200 creature processes beside their zero-work floor (the default)",
    "paper": "the paper's 5-creature fleet on the router and world buses beside their floors",
    "world": "the world's pure tick per creature, with and without the spatial index",
    "secure": "the same fleets with and without --secure",
    "campaign": "campaign runs a minute, forked and exec'd",
    "cluster": "a campaign on a local Dask cluster beside the local pool",
    "trace": "writing and reading MCAP traces",
}


def _folder() -> Path:
    return Path(__file__).resolve().parents[1] / "benchmarks"


def add_bench_parser(sub: Any) -> None:
    """The ``bench`` sub-command."""
    listing = "; ".join(f"{k}: {v}" for k, v in BENCHMARKS.items())
    p = sub.add_parser(
        "bench",
        help="run a benchmark of the source checkout (fleet, paper, world, secure, campaign, cluster, trace)",
        description=f"Benchmarks: {listing}. Options after WHICH go to the benchmark (try WHICH --help).",
    )
    p.add_argument("which", nargs="?", default="fleet", metavar="WHICH", help="which benchmark (default fleet)")
    p.add_argument("options", nargs=argparse.REMAINDER, help=argparse.SUPPRESS)


def _cmd_bench(args: argparse.Namespace) -> int:
    if args.which.startswith("-"):  # `coop bench --sizes 5,20`: options of the default benchmark
        args.options, args.which = [args.which, *args.options], "fleet"
    if args.which not in BENCHMARKS:
        raise ScenarioError(f"bench {args.which!r}: not one of {', '.join(BENCHMARKS)}")
    script = _folder() / f"bench_{args.which}.py"
    if not script.is_file():
        raise ScenarioError(f"bench: {script} not found; the benchmarks run from a source checkout (pip install -e .)")
    env = dict(os.environ)
    # The benchmarks import each other and the tests' helpers as top-level modules, as pytest's path does.
    paths = [str(_folder()), str(_folder().parent / "tests"), env.get("PYTHONPATH", "")]
    env["PYTHONPATH"] = os.pathsep.join(p for p in paths if p)
    return subprocess.run([sys.executable, str(script), *args.options], env=env, check=False).returncode


BENCH_COMMANDS = {"bench": _cmd_bench}
