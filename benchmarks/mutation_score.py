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
from protocol.scenario import Scenario

__all__ = ["GRID", "grid", "score"]

SCENARIOS = ("paper", "rescue-restart", "tug", "crowded", "same-target", "blocked-path", "moved-target")
SEEDS = (1, 2, 3, 4)
FAULTS: tuple[dict[str, object], ...] = ({}, {"loss": 0.3, "latency": (1, 3), "dup": 0.2})
GRID = len(SCENARIOS) * len(SEEDS) * len(FAULTS)


def grid() -> Iterator[tuple[str, int, Scenario]]:
    """Every run of the grid: (label, seed, scenario with its faults)."""
    for name in SCENARIOS:
        base = resolve_scenario(name)
        for faults in FAULTS:
            sc = msgspec.structs.replace(base, faults=msgspec.structs.replace(base.faults, **faults))
            for seed in SEEDS:
                label = f"{name} seed {seed}" + (" loss 0.3 latency 1..3 dup 0.2" if faults else "")
                yield label, seed, sc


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
        for label, seed, sc in grid():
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
    clean = [(label, f) for label, seed, sc in grid() if (f := flags(sc, seed))]
    return clean, [hunt(m) for m in MUTANTS]


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.parse_args()
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))
    t0 = time.monotonic()
    clean, rows = score()
    print(f"grid: {GRID} in-process runs ({', '.join(SCENARIOS)}; seeds {SEEDS[0]}..{SEEDS[-1]}; no faults, and")
    print("      loss 0.3, latency 1..3, dup 0.2)")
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
