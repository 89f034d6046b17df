"""What a space map costs each creature: its largest memory, ops a tick and RF bytes, beside the reactive co-op's.

``python benchmarks/map_state.py [--scenarios maps,paper,crowded,tight-budget] [--seed 1]`` runs each
scenario in process twice, with navigation "reactive" and "map", and prints one row per creature: the
largest memory it kept (bytes, against its state budget), its mean ops a tick, its RF bytes, and the
trims that kept its memory under budget, each with the reactive figure beside it.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass

import msgspec

from coop_actors.audit import Transcript
from coop_actors.campaign.inproc import run_inproc
from coop_actors.scenarios import resolve_scenario

__all__ = ["Cost", "costs"]


@dataclass(frozen=True, slots=True)
class Cost:
    """One creature's costs over a run."""

    state_peak: int
    ops_mean: float
    rf_bytes: int
    trims: int
    outcome: str


def costs(name: str, navigation: str, seed: int) -> dict[str, Cost]:
    """Each creature's costs in one in-process run of scenario `name`."""
    sc = msgspec.structs.replace(resolve_scenario(name), navigation=navigation)
    tr = Transcript(sc, seed)
    summary = run_inproc(sc, seed, tr)
    out: dict[str, Cost] = {}
    for c in sc.creatures:
        acts = [a for by in tr.acts.values() for n, a in by.items() if n == c.name]
        last = acts[-1].counters if acts else None
        out[c.name] = Cost(
            state_peak=max((a.state_bytes for a in acts), default=0),
            ops_mean=round(sum(a.ops for a in acts) / max(1, len(acts)), 1),
            rf_bytes=last.rf_bytes if last else 0,
            trims=last.state_trims if last else 0,
            outcome=summary.outcome,
        )
    return out


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scenarios", default="maps,paper,crowded,tight-budget")
    p.add_argument("--seed", type=int, default=1)
    ns = p.parse_args()
    print(
        f"{'scenario':<13} {'creature':<8} {'budget':>7}  {'state peak':>17}  {'ops a tick':>13}  "
        f"{'RF bytes':>15}  {'trims':>11}"
    )
    print(f"{'':<13} {'':<8} {'':>7}  {'reactive -> map':>17}  {'':>13}  {'':>15}  {'':>11}")
    for name in ns.scenarios.split(","):
        sc = resolve_scenario(name)
        before, after = costs(name, "reactive", ns.seed), costs(name, "map", ns.seed)
        for c in sc.creatures:
            b, a = before[c.name], after[c.name]
            print(
                f"{name:<13} {c.name:<8} {c.budget.state_bytes:>7}  {b.state_peak:>7} -> {a.state_peak:<7}  "
                f"{b.ops_mean:>5} -> {a.ops_mean:<5}  {b.rf_bytes:>6} -> {a.rf_bytes:<6}  {b.trims:>4} -> {a.trims:<4}"
            )
        print(f"{name:<13} outcome: {before[sc.creatures[0].name].outcome} -> {after[sc.creatures[0].name].outcome}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
