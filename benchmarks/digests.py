"""Record or check the trace digests of a fixed set of runs: every built-in scenario, seeds 1-3, faults or not.

``python benchmarks/digests.py record FILE`` runs each as a real fleet (``coop run --json``) and writes
the digests; ``check FILE`` runs them again and prints every run whose digest changed (exit 1 if any).
``--engine inproc`` does the same in one process, through the in-process engine.
A restructuring that must not change behaviour is checked this way before it lands.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path


def _builtins() -> tuple[str, ...]:
    from coop_actors.scenarios import builtin_names

    return tuple(builtin_names())


SCENARIOS = _builtins()
SEEDS = (1, 2, 3)
# Robot faults of every kind at once, at fair levels, over a lossy radio.
ROBOT = (
    "sonar_miss=0.05,sonar_phantom=0.02,sonar_noise=2,vision_fail=0.1,vision_noise=3,"
    "slip=0.1,drift=3,stall=0.02,grasp_fail=0.2,tow_slip=0.02"
)
FAULTS: dict[str, tuple[str, ...]] = {
    "none": (),
    "faults": ("--loss", "0.2", "--latency", "1..3", "--dup", "0.1"),
    "robot": ("--loss", "0.1", "--robot", ROBOT),
}


def runs() -> list[tuple[str, int, str]]:
    """Every (scenario, seed, fault set) of the fixed set."""
    return [(sc, seed, f) for sc in SCENARIOS for seed in SEEDS for f in FAULTS]


def fleet_digest(scenario: str, seed: int, faults: str) -> str:
    argv = [sys.executable, "-m", "coop_actors", "run", scenario, "--seed", str(seed), *FAULTS[faults]]
    proc = subprocess.run([*argv, "--no-trace", "--json"], capture_output=True, text=True, timeout=600)
    doc = json.loads(proc.stdout.strip().splitlines()[-1])
    return str(doc["trace_digest"])


def inproc_digest(scenario: str, seed: int, faults: str) -> str:
    import msgspec

    from coop_actors.campaign.inproc import run_inproc
    from coop_actors.scenarios import resolve_scenario
    from protocol.robot_notation import parse_robot_specs

    sc = resolve_scenario(scenario)
    if faults == "faults":
        plan = msgspec.structs.replace(sc.faults, loss=0.2, latency=(1, 3), dup=0.1)
        sc = msgspec.structs.replace(sc, faults=plan)
    elif faults == "robot":
        plan = msgspec.structs.replace(sc.faults, loss=0.1, robot=parse_robot_specs([ROBOT], sc.faults.robot))
        sc = msgspec.structs.replace(sc, faults=plan)
    summary = run_inproc(sc, seed)
    return summary.trace_digest


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=("record", "check"))
    p.add_argument("file", type=Path)
    p.add_argument("--engine", choices=("fleet", "inproc"), default="fleet")
    args = p.parse_args()
    digest = fleet_digest if args.engine == "fleet" else inproc_digest
    now = {f"{sc} {seed} {f}": digest(sc, seed, f) for sc, seed, f in runs()}
    if args.mode == "record":
        args.file.write_text(json.dumps(now, indent=1) + "\n")
        print(f"recorded {len(now)} digests in {args.file}")
        return 0
    before = json.loads(args.file.read_text())
    changed = [k for k in before if now.get(k) != before[k]]
    for k in changed:
        print(f"changed: {k}: {before[k]} -> {now.get(k)}")
    print(f"{len(before) - len(changed)} of {len(before)} digests unchanged ({args.engine})")
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
