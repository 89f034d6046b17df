"""Shrinking a failing run's fault schedule (pure: the runner is a function given to it).

Order: drop whole fault kinds (loss, latency, dup, reorder, per-kind faults, partitions, kills); then
partitions, kills and per-kind faults one by one; then loss, dup and reorder towards 0 and latency towards
its lower end. A candidate is kept when it
still fails the same way; runs are deterministic, so each candidate is tried once.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, replace
from typing import Any

from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.settings import Setting

__all__ = ["ShrinkResult", "Step", "same_failure", "shrink"]

LADDER = (0.25, 0.5, 0.75)  # fractions of the current loss tried, smallest first
MIN_PROBABILITY = 0.01  # below this a probability is tried as 0 and shrinking it stops


@dataclass(frozen=True, slots=True)
class Step:
    """One candidate tried: what was removed, the resulting setting, and whether it still failed."""

    what: str
    setting: Setting
    fails: bool


@dataclass(slots=True)
class ShrinkResult:
    """The original setting, the smallest that still fails, and every step tried."""

    original: Setting
    smallest: Setting
    steps: list[Step] = field(default_factory=list)

    @property
    def runs(self) -> int:
        return len(self.steps)


def _task_ids(rec: RunRecord) -> set[tuple[str, str, str, str]]:
    return {(f.creature, f.kind, f.target, f.cause) for f in rec.failures}


def same_failure(original: RunRecord, candidate: RunRecord) -> bool:
    """Whether a candidate fails like the original: in the same class (bug or fault-explained), and with a
    failed checker in common or a task failing for the same cause."""
    if original.run_class != candidate.run_class:
        return False  # a bug must stay a bug while it shrinks: faults that explain it would hide it
    # The cause is part of it: a schedule that fails the task differently (say, stuck instead of cut off)
    # is another failure, and shrinking towards it would lose the one being chased.
    if set(original.failed_checkers) & set(candidate.failed_checkers):
        return True
    return bool(_task_ids(original) & _task_ids(candidate))


def _towards_zero(value: float) -> Iterable[float]:
    if value < MIN_PROBABILITY:
        return [0.0]
    return [round(value * f, 4) for f in LADDER]


def shrink(setting: Setting, fails: Callable[[Setting], bool], max_runs: int = 40) -> ShrinkResult:
    """Remove faults from setting while fails(candidate) holds; at most max_runs candidates are run."""
    result = ShrinkResult(setting, setting)
    tried: dict[Setting, bool] = {}

    def attempt(what: str, cand: Setting) -> bool:
        if cand == result.smallest or len(tried) >= max_runs:
            return False
        if cand not in tried:
            tried[cand] = fails(cand)
            result.steps.append(Step(what, cand, tried[cand]))
        if tried[cand]:
            result.smallest = cand
        return tried[cand]

    kinds: list[tuple[str, dict[str, Any]]] = [
        ("loss", {"loss": 0.0}),
        ("latency", {"latency": (1, 1)}),
        ("dup", {"dup": 0.0}),
        ("reorder", {"reorder": 0.0}),
        ("kind faults", {"kinds": ()}),
        ("robot faults", {"robot": ()}),
        ("partitions", {"partitions": ()}),
        ("kills", {"kills": ()}),
    ]
    for what, change in kinds:
        attempt(f"drop all {what}", replace(result.smallest, **change))
    for p in list(result.smallest.partitions):
        if len(result.smallest.partitions) > 1:
            rest = tuple(x for x in result.smallest.partitions if x != p)
            attempt(f"drop partition {p}", replace(result.smallest, partitions=rest))
    for k in list(result.smallest.kills):
        if len(result.smallest.kills) > 1:
            attempt(f"drop kill {k}", replace(result.smallest, kills=tuple(x for x in result.smallest.kills if x != k)))
    for k in list(result.smallest.kinds):
        if len(result.smallest.kinds) > 1:
            attempt(f"drop kind {k}", replace(result.smallest, kinds=tuple(x for x in result.smallest.kinds if x != k)))
    probabilities: list[tuple[str, Callable[[Setting], float], Callable[[Setting, float], Setting]]] = [
        ("loss", lambda s: s.loss, lambda s, v: replace(s, loss=v)),
        ("dup", lambda s: s.dup, lambda s, v: replace(s, dup=v)),
        ("reorder", lambda s: s.reorder, lambda s, v: replace(s, reorder=v)),
    ]
    for name, get, put in probabilities:
        while get(result.smallest) > 0.0 and len(tried) < max_runs:
            ladder = _towards_zero(get(result.smallest))
            if not any(attempt(f"{name} {v:g}", put(result.smallest, v)) for v in ladder):
                break
    lo, hi = result.smallest.latency
    for cand_hi in sorted({lo, (lo + hi) // 2}):
        if cand_hi < hi and attempt(f"latency {lo}..{cand_hi}", replace(result.smallest, latency=(lo, cand_hi))):
            break
    return result
