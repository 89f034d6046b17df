"""The mutation score: how many planted bugs (benchmarks/mutants.py) the ground-truth checkers catch.

``python benchmarks/mutation_score.py`` runs a fixed grid of at most 100 in-process runs (built-in
scenarios x seeds x fair faults) with the unmodified code, which must flag nothing, then with each
mutant until the checker it plants a bug for flags it. It prints one row a mutant and the score,
and exits 1 unless every mutant is caught and the unmodified code is clean.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass

import msgspec
import structlog
from mutants import MUTANTS, Mutant

from coop_actors.audit import Transcript, audit
from coop_actors.campaign.inproc import run_inproc
from coop_actors.scenarios import resolve_scenario
from protocol.notation import parse_kill
from protocol.robot_notation import parse_robot_specs
from protocol.scenario import Scenario

__all__ = ["GRID", "MAP_GRID", "grid", "map_grid", "score"]

SCENARIOS = ("paper", "rescue-restart", "tug", "crowded", "same-target", "blocked-path", "moved-target")
SEEDS = (1, 2, 3, 4)
# Every robot fault at a fair level, a battery that runs flat (r2's, towing), and the loop stalls that make
# late acts: the rare paths the robot checkers watch. These runs stop at ROBOT_TICKS: a run whose retriever
# ran flat would otherwise wait out the scenario's limit, and the checkers have seen all they need by then.
ROBOT = (
    "sonar_miss=0.05,sonar_phantom=0.02,sonar_noise=2,vision_fail=0.1,vision_misread=0.05,vision_bias=0.02,"
    "vision_noise=3,slip=0.1,drift=3,stall=0.02,grasp_fail=0.2,tow_slip=0.02,loop_stall=0.02"
)
ROBOT_TICKS = 800
FAULTS: tuple[tuple[str, dict[str, object]], ...] = (
    ("", {}),
    (" loss 0.3 latency 1..3 dup 0.2", {"loss": 0.3, "latency": (1, 3), "dup": 0.2}),
    (" loss 0.1 robot", {"loss": 0.1, "robot": parse_robot_specs([ROBOT, "r2:battery=700"])}),
)
# And a carrier lost for good: the paper's r3 killed mid-retrieval, so its task must be handed over.
LOST: tuple[tuple[str, str, dict[str, object]], ...] = (("paper", " kill r3@60", {"kills": [parse_kill("r3@60")]}),)
GRID = len(SCENARIOS) * len(SEEDS) * len(FAULTS) + len(LOST) * len(SEEDS)


# The space maps' grid: the map-guided co-op (navigation = "map") on the scenarios with obstacles in the way.
MAP_SCENARIOS = ("paper", "crowded", "blocked-path", "moved-target", "rescue-restart")
MAP_SEEDS = (1, 2)
MAP_FAULTS = FAULTS[:2]
MAP_GRID = len(MAP_SCENARIOS) * len(MAP_SEEDS) * len(MAP_FAULTS)


def map_grid() -> Iterator[tuple[str, int, Scenario]]:
    """Every run of the space maps' grid: (label, seed, scenario with its faults)."""
    for name in MAP_SCENARIOS:
        for label, faults in MAP_FAULTS:
            base = resolve_scenario(name)
            sc = msgspec.structs.replace(base, navigation="map", faults=msgspec.structs.replace(base.faults, **faults))
            for seed in MAP_SEEDS:
                yield f"{name} maps seed {seed}{label}", seed, sc


def grid() -> Iterator[tuple[str, int, Scenario]]:
    """Every run of the grid: (label, seed, scenario with its faults)."""
    cases = [(name, label, faults) for name in SCENARIOS for label, faults in FAULTS]
    cases[len(FAULTS) : len(FAULTS)] = LOST  # beside the paper's own runs: a hunt meets them early
    for name, label, faults in cases:
        base = resolve_scenario(name)
        sc = msgspec.structs.replace(base, faults=msgspec.structs.replace(base.faults, **faults))
        if "robot" in faults:
            sc = msgspec.structs.replace(sc, max_ticks=min(sc.max_ticks, ROBOT_TICKS))
        for seed in SEEDS:
            yield f"{name} seed {seed}{label}", seed, sc


def flags(sc: Scenario, seed: int) -> dict[str, int]:
    """The checkers that flag one run, with how many violations each found."""
    tr = Transcript(sc, seed)
    run_inproc(sc, seed, tr)
    return {name: len(v) for name, v in audit(tr).items() if v}


@dataclass(slots=True)
class Row:
    mutant: Mutant
    caught_by: dict[str, int]
    runs: int
    first: str = ""

    @property
    def caught(self) -> bool:
        return self.mutant.checker in self.caught_by


def hunt(m: Mutant) -> Row:
    """Run the grid with m applied until its checker flags a run (or the grid ends)."""
    row = Row(m, {}, 0)
    with m.applied():
        for label, seed, sc in map_grid() if m.grid == "maps" else grid():
            row.runs += 1
            try:
                found = flags(sc, seed)
            except Exception as exc:  # a mutant may crash the run: that is caught, but not by a checker
                found = {f"crash:{type(exc).__name__}": 1}
            for k, n in found.items():
                row.caught_by[k] = row.caught_by.get(k, 0) + n
            if m.checker in found:
                row.first = label
                break
    return row


def score() -> tuple[list[tuple[str, dict[str, int]]], list[Row]]:
    """The unmodified code's flags on the whole grid, and every mutant's row."""
    clean = [(label, f) for label, seed, sc in [*grid(), *map_grid()] if (f := flags(sc, seed))]
    return clean, [hunt(m) for m in MUTANTS]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.parse_args()
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    t0 = time.monotonic()
    clean, rows = score()
    print(f"grid: {GRID} in-process runs ({', '.join(SCENARIOS)}; seeds {SEEDS[0]}..{SEEDS[-1]}; no faults,")
    print("      loss 0.3 latency 1..3 dup 0.2, and loss 0.1 with every robot fault; paper with r3 killed at 60)")
    print(f"maps: {MAP_GRID} in-process runs, navigation = map ({', '.join(MAP_SCENARIOS)}; seeds 1..{MAP_SEEDS[-1]};")
    print("      no faults, and loss 0.3 latency 1..3 dup 0.2)")
    print(f"unmodified code: {'nothing flagged' if not clean else f'{len(clean)} runs flagged'}")
    for label, f in clean:
        print(f"  {label}: {f}")
    print(f"\n{'mutant':<36} {'planted for':<13} {'caught':<7} {'runs':>4}  flagged by (violations)")
    for r in rows:
        by = ", ".join(f"{k} ({n})" for k, n in sorted(r.caught_by.items())) or "-"
        print(f"{r.mutant.name:<36} {r.mutant.checker:<13} {'yes' if r.caught else 'NO':<7} {r.runs:>4}  {by}")
    caught = sum(r.caught for r in rows)
    print(f"\nmutation score: {caught}/{len(rows)} = {100 * caught / len(rows):.0f} %  ({time.monotonic() - t0:.0f} s)")
    return 0 if caught == len(rows) and not clean else 1


if __name__ == "__main__":
    sys.exit(main())
