"""A creature's counters as its loop keeps them: mutable, snapshotted into the Counters each act reports."""

from __future__ import annotations

from dataclasses import dataclass

from protocol.messages import Counters

__all__ = ["Counts"]


@dataclass(slots=True)
class Counts:
    """Mutable counters behind the immutable Counters snapshot sent with each act."""

    rf_sent: int = 0
    rf_bytes: int = 0
    rf_delivered: int = 0
    rf_dropped: int = 0
    rf_duplicated: int = 0
    rf_deferred: int = 0
    rf_late: int = 0
    ops_overruns: int = 0
    state_overruns: int = 0
    rf_overruns: int = 0
    rejected: int = 0
    queue_overflow: int = 0
    rf_missing: int = 0
    inbox_deferred: int = 0
    inbox_dropped: int = 0
    plan_degraded: int = 0
    upkeep_deferred: int = 0
    state_trims: int = 0
    rf_heard: int = 0

    def snapshot(self) -> Counters:
        return Counters(
            self.rf_sent,
            self.rf_bytes,
            self.rf_delivered,
            self.rf_dropped,
            self.rf_duplicated,
            self.rf_deferred,
            self.rf_late,
            self.ops_overruns,
            self.state_overruns,
            self.rf_overruns,
            self.rejected,
            self.queue_overflow,
            self.rf_missing,
            self.inbox_deferred,
            self.inbox_dropped,
            self.plan_degraded,
            self.upkeep_deferred,
            self.state_trims,
            self.rf_heard,
        )
