"""Wall-clock marks of where a lockstep tick goes, for `benchmarks/bench_fleet.py`; off unless asked for.

With ``COOP_TICK_PHASES=DIR`` in its environment, the world and every creature record
``(phase, tick, time.monotonic())`` at fixed points of each tick and write them to
``DIR/<name>.json`` when they stop. CLOCK_MONOTONIC is one clock for every process on a
machine, so marks from different processes can be subtracted. Nothing here reaches a
message, a summary or the trace digest.
"""

from __future__ import annotations

import json
import os
import statistics
import time
from pathlib import Path
from typing import Any

__all__ = ["PHASES_ENV", "PhaseMarks", "tick_breakdown"]

PHASES_ENV = "COOP_TICK_PHASES"


class PhaseMarks:
    """Marks of one process; mark() costs one list append when on, one attribute test when off."""

    def __init__(self, name: str) -> None:
        self.name = name
        self.dir = os.environ.get(PHASES_ENV) or None
        self.on = self.dir is not None
        self.marks: list[tuple[str, int, float]] = []

    def mark(self, phase: str, tick: int) -> None:
        if self.on:
            self.marks.append((phase, tick, time.monotonic()))

    def dump(self) -> None:
        if self.dir is not None:
            Path(self.dir, f"{self.name}.json").write_text(json.dumps(self.marks))


def _load(d: Path) -> tuple[list[Any], list[list[Any]]]:
    world: list[Any] = []
    creatures: list[list[Any]] = []
    for f in sorted(d.glob("*.json")):
        marks = json.loads(f.read_text())
        if f.stem == "world":
            world = marks
        elif marks:
            creatures.append(marks)
    return world, creatures


def tick_breakdown(d: Path, skip: int = 100) -> dict[str, float]:
    """Median microseconds of each part of a tick, from the marks in d (the first `skip` ticks left out)."""
    world, creatures = _load(d)
    at: dict[str, dict[int, float]] = {}
    for phase, tick, t in world:
        at.setdefault(phase, {})[tick] = t
    rx: dict[int, list[float]] = {}
    sent: dict[int, list[float]] = {}
    work: list[float] = []
    for marks in creatures:
        got: dict[int, float] = {}
        for phase, tick, t in marks:
            if phase == "rx":
                got[tick] = t
                rx.setdefault(tick, []).append(t)
            elif phase == "act":
                sent.setdefault(tick, []).append(t)
                if tick in got:
                    work.append(t - got[tick])
    start, published, acted = at.get("start", {}), at.get("published", {}), at.get("acted", {})
    ticks = [t for t in published if t > skip and t in acted and t + 1 in start and t in rx and t in sent]
    if not ticks:
        return {}

    def med(xs: list[float]) -> float:
        return round(statistics.median(xs) * 1e6, 1)

    return {
        "ticks": float(len(ticks)),
        "world_publish_us": med([published[t] - start[t] for t in ticks]),
        "to_first_creature_us": med([min(rx[t]) - published[t] for t in ticks]),
        "to_last_creature_us": med([max(rx[t]) - published[t] for t in ticks]),
        "creature_work_us": med(work),
        "last_act_to_world_us": med([acted[t] - max(sent[t]) for t in ticks]),
        "world_step_us": med([start[t + 1] - acted[t] for t in ticks]),
        "period_us": med([start[t + 1] - start[t] for t in ticks]),
    }
