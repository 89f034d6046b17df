"""Where a paper tick's CPU goes in every process, beside the in-process engine (``coop bench paper --profile DIR``).

One more paper fleet (`coop run paper --seed 1 --no-trace`, world bus) runs with ``COOP_SAMPLE=DIR``: each
creature, the world and the recorder run under pyinstrument's sampler on their main thread's CPU clock
and write ``DIR/<role>.txt`` (the call tree) and ``DIR/<role>.json``. Each role's CPU a tick is split into
its work (a creature's brain and budgeted loop, the world's step and sensing, the recorder's file), the
codec, calls into Zenoh, the hand-off and event loop, bookkeeping (logs, counters) and Zenoh's own threads.
The sampler costs CPU of its own, more in code of many small calls, so the shares are read from the
profile and the absolute figures beside them come from the unprofiled runs of the same benchmark.
Beside them: the in-process engine's `CreatureLoop.step`, the brain and its budgeted loop alone.
"""

from __future__ import annotations

import asyncio
import json
import os
import statistics
import time
from pathlib import Path
from typing import Any

from coop_actors.launcher import RunConfig, launch, new_run_id
from coop_actors.roles import SAMPLE_ENV
from coop_actors.sampling import KINDS, split
from coop_actors.scenarios import resolve_scenario

__all__ = ["inproc_step_us", "profile_paper", "profile_table"]

COLUMNS = [*KINDS, "zenoh threads"]


def _profiled_run(folder: Path) -> int:
    """One sampled paper fleet; its ticks."""
    sc = resolve_scenario("paper")
    # As the timed runs: --no-trace, so recorded to a scratch file for the checkers, audited, deleted.
    cfg = RunConfig(scenario=sc, seed=1, run_id=new_run_id(sc.name, 1), argv=["paper", "--seed", "1"], bus="world")
    os.environ[SAMPLE_ENV] = str(folder)
    try:
        summary = asyncio.run(launch(cfg))
    finally:
        del os.environ[SAMPLE_ENV]
    return summary.ticks


def inproc_step_us(repeat: int = 5) -> float:
    """Median over runs of the in-process engine's CreatureLoop.step, microseconds per creature a tick."""
    from coop_actors.campaign.inproc import run_inproc
    from coop_actors.loop import CreatureLoop

    step = CreatureLoop.step
    spent: list[float] = []
    calls = [0]

    def timed(self: CreatureLoop, *args: Any, **kw: Any) -> Any:
        t0 = time.perf_counter()
        try:
            return step(self, *args, **kw)
        finally:
            spent[-1] += time.perf_counter() - t0
            calls[0] += 1

    per_run: list[float] = []
    CreatureLoop.step = timed  # type: ignore[method-assign]
    try:
        for _ in range(repeat):
            spent.append(0.0)
            calls[0] = 0
            run_inproc(resolve_scenario("paper"), 1)
            per_run.append(spent[-1] / max(1, calls[0]) * 1e6)
    finally:
        CreatureLoop.step = step  # type: ignore[method-assign]
    return round(statistics.median(per_run), 1)


def profile_paper(folder: Path, creature_cpu_us: float | None, floor_cpu_us: float | None = None) -> dict[str, Any]:
    """Run the sampled fleet into folder; each role's profiled CPU a tick, its split, and the baselines."""
    folder.mkdir(parents=True, exist_ok=True)
    ticks = _profiled_run(folder)
    roles: dict[str, dict[str, Any]] = {}
    creatures: list[dict[str, float]] = []
    for path in sorted(folder.glob("*.json")):
        doc = json.loads(path.read_text())
        parts = split(doc)
        cpu = float(doc["process_cpu_s"])
        row = {"cpu_us_per_tick": round(cpu / ticks * 1e6, 1), **{k: round(v / cpu, 3) for k, v in parts.items()}}
        if doc["role"] in ("world", "recorder"):
            roles[doc["role"]] = row
        else:
            creatures.append(row)
    if creatures:
        # The creature whose CPU a tick is the median of the five: one process's own split (medians of each share
        # taken apart would not add up to its CPU).
        roles["creature (the median of 5)"] = sorted(creatures, key=lambda c: c["cpu_us_per_tick"])[len(creatures) // 2]
    step = inproc_step_us()
    return {
        "ticks": ticks,
        "folder": str(folder),
        "roles": roles,
        "inproc_step_us": step,
        "creature_cpu_us_per_tick": creature_cpu_us,
        "creature_over_step": round(creature_cpu_us / step, 1) if creature_cpu_us and step else None,
        # A zero-work creature of the floor: its CPU a tick bounds from below what any creature's shell costs.
        "floor_creature_cpu_us_per_tick": floor_cpu_us,
        "floor_over_step": round(floor_cpu_us / step, 1) if floor_cpu_us and step else None,
    }


def profile_table(doc: dict[str, Any]) -> list[str]:
    """The README's table: each role's CPU a tick under the sampler and the shares of where it went."""
    lines = [
        f"where a tick's CPU goes (one sampled paper fleet, {doc['ticks']} ticks; profiles in {doc['folder']})",
        "| process | CPU a tick, sampled | " + " | ".join(COLUMNS) + " |",
        "|---|---|" + "---|" * len(COLUMNS),
    ]
    for role, row in doc["roles"].items():
        shares = " | ".join(f"{row[k]:.0%}" for k in COLUMNS)
        lines.append(f"| {role} | {row['cpu_us_per_tick']:.0f} us | {shares} |")
    if doc["creature_cpu_us_per_tick"]:
        lines.append(
            f"a creature unprofiled: {doc['creature_cpu_us_per_tick']:.0f} us of CPU a tick from its first step to"
            f" its run's end (the timed runs above); its brain and budgeted loop in the in-process engine:"
            f" {doc['inproc_step_us']:.1f} us a tick, so {doc['creature_over_step']}x (the target is 2x)"
        )
    if doc.get("floor_creature_cpu_us_per_tick"):
        lines.append(
            f"a zero-work creature of the floor (it takes the tick and answers, nothing else):"
            f" {doc['floor_creature_cpu_us_per_tick']:.0f} us of CPU a tick, {doc['floor_over_step']}x the loop step"
        )
    return lines
