"""The run summary: what `coop run --json` prints, the world writes and campaigns read (pure types)."""

from __future__ import annotations

from typing import Literal

from msgspec import Struct

from protocol.faults import FaultPlan
from protocol.messages import Counters, Event, MsgId, TaskResult, Verdict

__all__ = [
    "CheckResult",
    "Checks",
    "CreatureTally",
    "Finding",
    "Outcome",
    "ProcessInfo",
    "RunSummary",
    "Timing",
    "WorldTally",
]

# How a run ended: every task ended ("done"), some did not succeed ("failed"), the tick limit came
# first ("max_ticks"), it was stopped ("interrupted"), its processes never all joined, or it broke.
Outcome = Literal["done", "failed", "max_ticks", "interrupted", "startup_failed", "error"]


class CreatureTally(Counters, frozen=True):
    """A creature's last counters, with what only the world knows of it."""

    missed_ticks: int = 0
    inc: int = 1


class WorldTally(Struct, frozen=True):
    """The world service's own counters."""

    rejected: int = 0
    late_acts: int = 0


class Timing(Struct, frozen=True):
    """Wall-clock figures of a run (never in its digest)."""

    startup_s: float | None = None
    ticks_per_s: float | None = None
    run_s: float = 0.0


class Finding(Struct, frozen=True):
    """One violation a checker found: which checker, at which tick, what was wrong, who and which messages."""

    checker: str
    tick: int
    detail: str
    creatures: list[str] = []
    messages: list[MsgId] = []

    @classmethod
    def of(cls, v: Verdict) -> Finding:
        return cls(v.checker, v.tick, v.detail)


class CheckResult(Struct, frozen=True):
    """One checker's result: how much it checked (messages, or ticks), and the first violations."""

    violations: list[Finding] = []
    count: int = 0
    checked: int = 0
    late: list[Finding] = []  # a wall-clock run's copies the machine made late, each with its cause (not violations)
    late_count: int = 0


class Checks(Struct, frozen=True):
    """The world's checkers at the end of a run."""

    rf_delivery: CheckResult = CheckResult()
    safety: CheckResult = CheckResult()
    audit: dict[str, CheckResult] = {}  # the ground-truth checkers over the run's transcript, by name


class ProcessInfo(Struct, frozen=True):
    """One process the launcher started, and how it ended."""

    name: str
    role: str
    pid: int
    exit_code: int | None = None


class RunSummary(Struct, frozen=True, kw_only=True):
    """One run, as its world saw it; the launcher adds its processes, the reproduction and the trace path."""

    run_id: str
    seed: int
    scenario: str = ""
    max_ticks: int = 0
    faults: FaultPlan = FaultPlan()
    ticks: int = 0
    outcome: Outcome = "error"
    tasks: list[TaskResult] = []
    counters: dict[str, CreatureTally] = {}
    world: WorldTally = WorldTally()
    events: list[Event] = []
    timing: Timing = Timing()
    trace_digest: str = ""
    checks: Checks = Checks()
    peak_rss_kb: dict[str, int] = {}
    processes: list[ProcessInfo] = []
    reproduce: str = ""
    trace: str | None = None
    engine: Literal["fleet", "inproc", "replay"] = "fleet"
    cpu_ms: dict[str, int] = {}  # each creature incarnation's CPU time (user and system), from its bye
    pss_kb: dict[str, int] = {}  # each creature incarnation's proportional set size as it left, from its bye
    # What `coop run` exits with and its name (coop_actors.exits has the table); unset in the world's own file.
    exit_code: int | None = None
    verdict: str = ""
    coverage: dict[str, int] = {}  # what the run walked: probe -> times (coop_actors.audit.coverage)
    ticking_cpu_ms: dict[str, int] = {}  # each creature incarnation's CPU from its first step to its run's end
