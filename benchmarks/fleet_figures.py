"""Figures of fleet runs for bench_fleet: what the bus brought the creatures, and their CPU a tick."""

from __future__ import annotations

import statistics
from typing import Any

from protocol.summary import RunSummary

__all__ = ["carried", "cpu_per_tick", "everywhere_row", "everywhere_text", "heard", "pss_of", "ticking_cpu_per_tick"]


def heard(runs: list[RunSummary]) -> float:
    """Messages the bus brought the creatures a tick (their loops count them), median over runs."""
    return float(statistics.median(sum(c.rf_heard for c in r.counters.values()) / max(1, r.ticks) for r in runs))


def carried(runs: list[RunSummary]) -> float:
    """Bytes the bus carried to the creatures a tick: the messages they heard at the mean size sent."""
    return float(
        statistics.median(
            sum(c.rf_heard for c in r.counters.values())
            * sum(c.rf_bytes for c in r.counters.values())
            / max(1, sum(c.rf_sent for c in r.counters.values()))
            / max(1, r.ticks)
            for r in runs
        )
    )


def pss_of(runs: list[RunSummary]) -> list[int]:
    """Every creature process's proportional set size as it left, in KiB (what it alone costs the machine)."""
    return [kb for r in runs for kb in r.pss_kb.values()]


def cpu_per_tick(runs: list[RunSummary]) -> list[float]:
    """Each run's CPU time a tick per creature process, in microseconds (from the byes)."""
    return [sum(r.cpu_ms.values()) / max(1, len(r.cpu_ms)) / max(1, r.ticks) * 1000 for r in runs if r.cpu_ms]


def ticking_cpu_per_tick(runs: list[RunSummary]) -> list[float]:
    """Each run's CPU a tick per creature process from its first step to its run's end (no start-up, no leaving)."""
    per = [(sum(r.ticking_cpu_ms.values()) / len(r.ticking_cpu_ms), r.ticks) for r in runs if r.ticking_cpu_ms]
    return [ms / max(1, ticks) * 1000 for ms, ticks in per]


def everywhere_row(runs: list[RunSummary], everywhere: list[RunSummary]) -> dict[str, Any]:
    """The same fleet with every message carried to every creature (COOP_RF_EVERYWHERE=1), beside the ranged bus."""
    cpu = cpu_per_tick(everywhere)
    return {
        "ticks_per_s": round(statistics.median(r.timing.ticks_per_s or 0.0 for r in everywhere), 1),
        "rf_heard_per_tick": round(heard(everywhere), 1),
        "rf_bytes_carried_per_tick": round(carried(everywhere), 1),
        "cpu_us_per_tick_per_process": round(statistics.median(cpu), 1) if cpu else None,
        "missed_ticks": sum(c.missed_ticks for r in everywhere for c in r.counters.values()),
        "same_digests": [r.trace_digest for r in runs] == [r.trace_digest for r in everywhere],
    }


def everywhere_text(row: dict[str, Any]) -> str:
    return (
        f"with every message carried everywhere: {row['ticks_per_s']} ticks/s, {row['rf_heard_per_tick']} messages"
        f" heard and {row['rf_bytes_carried_per_tick']:.0f} B carried a tick, CPU per tick per creature"
        f" {row['cpu_us_per_tick_per_process']} us, missed ticks {row['missed_ticks']}, same digests"
        f" {row['same_digests']}"
    )
