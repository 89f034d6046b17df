"""The run's summary as the world's core makes it at the end (the core's last operation, kept apart)."""

from __future__ import annotations

import hashlib

import msgspec

from protocol.faults import FaultPlan
from protocol.messages import Bye, Event
from protocol.scenario import Scenario
from protocol.summary import CheckResult, Checks, CreatureTally, Finding, Outcome, RunSummary, Timing, WorldTally
from world_service.checkers import RfLedger, Violation
from world_service.members import Member
from world_service.state import WorldState
from world_service.tasks import TaskBook

__all__ = ["RunSummaries"]


class RunSummaries:
    """The summary of what a ``WorldCore`` holds when its run ends (it inherits this; the fields are its own)."""

    sc: Scenario
    seed: int
    run_id: str
    state: WorldState
    members: dict[str, Member]
    tasks: TaskBook
    events: list[Event]
    late_acts: int
    plan: FaultPlan
    digest: hashlib.blake2b
    audit: tuple[int, list[Violation]]
    ledger: RfLedger
    violations: list[Violation]
    byes: dict[str, Bye]

    def summary(self, outcome: Outcome, timing: Timing, rejected: int) -> RunSummary:
        """The run's summary as `coop run --json` prints it (without the launcher's processes)."""
        ticks = self.state.tick
        results = self.tasks.results(ticks)
        if outcome in ("done", "max_ticks") and any(r.status != "done" for r in results):
            outcome = "failed"
        checked, rf_violations = self.audit
        return RunSummary(
            run_id=self.run_id,
            seed=self.seed,
            scenario=self.sc.name,
            max_ticks=self.sc.max_ticks,
            faults=self.plan,
            ticks=ticks,
            outcome=outcome,
            tasks=results,
            counters={
                n: CreatureTally(**msgspec.structs.asdict(m.counters), missed_ticks=m.missed, inc=m.inc)
                for n, m in sorted(self.members.items())
            },
            world=WorldTally(rejected=rejected, late_acts=self.late_acts),
            events=self.events,
            timing=timing,
            trace_digest=self.digest.hexdigest(),
            checks=Checks(
                rf_delivery=CheckResult(
                    [Finding.of(v) for v in rf_violations[:100]],
                    len(rf_violations),
                    checked,
                    late=[
                        Finding("late", x.owed_at if x.delivered_at is None else x.delivered_at, x.detail, [x.receiver])
                        for x in self.ledger.lates[:100]
                    ],
                    late_count=len(self.ledger.lates),
                ),
                safety=CheckResult([Finding.of(v) for v in self.violations[:100]], len(self.violations), ticks),
            ),
            peak_rss_kb={k: b.peak_rss_kb for k, b in self.byes.items() if b.peak_rss_kb},
            cpu_ms={k: b.cpu_ms for k, b in self.byes.items()},
            pss_kb={k: b.pss_kb for k, b in self.byes.items() if b.pss_kb},
            ticking_cpu_ms={k: b.ticking_cpu_ms for k, b in self.byes.items() if b.ticking_cpu_ms},
        )
