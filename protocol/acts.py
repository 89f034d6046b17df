"""Creature to world: hello, the act of each tick with its events, bye; and how a task ended."""

from __future__ import annotations

from msgspec import Struct

from protocol.envelope import Msg, MsgId
from protocol.kinds import CreatureKind, EventKind
from protocol.wire import Degrees, Int16, Name, UInt16, UInt32

__all__ = [
    "Act",
    "ActMsg",
    "ArmCommand",
    "Bye",
    "Counters",
    "Event",
    "Hello",
    "SenseRequest",
    "TaskResult",
]


class ArmCommand(Struct, frozen=True):
    """Arm actuation for one tick."""

    extend: bool = False
    direction: Degrees | None = None
    grasp: Name | None = None
    release: bool = False


class SenseRequest(Struct, frozen=True):
    """A vision request, answered in the next observation."""

    request: str
    object: Name | None = None
    x: Int16 = 0
    y: Int16 = 0
    exclude: Name | None = None


class Counters(Struct, frozen=True):
    """A creature's cumulative counters, reported with every act.

    ops_overruns counts ticks in which the ops budget cut some stage short (inbox, upkeep, plan or
    sending); state_overruns ticks whose memory had to be trimmed to fit the state budget.
    """

    rf_sent: UInt32 = 0
    rf_bytes: UInt32 = 0
    rf_delivered: UInt32 = 0
    rf_dropped: UInt32 = 0
    rf_duplicated: UInt32 = 0
    rf_deferred: UInt32 = 0
    rf_late: UInt32 = 0
    ops_overruns: UInt32 = 0
    state_overruns: UInt32 = 0
    rf_overruns: UInt32 = 0
    rejected: UInt32 = 0
    queue_overflow: UInt32 = 0
    rf_missing: UInt32 = 0
    inbox_deferred: UInt32 = 0  # messages left waiting for a later tick (ops or Budget.inbox), summed over ticks
    inbox_dropped: UInt32 = 0  # waiting messages dropped, the oldest first (past the backlog cap, or to fit state)
    plan_degraded: UInt32 = 0  # ticks whose plan could not be afforded: survival, else the last heading slowed
    upkeep_deferred: UInt32 = 0  # ticks whose protocol upkeep (hop and help timers) waited for the next tick
    state_trims: UInt32 = 0  # passes that dropped the oldest memories to fit the state budget
    rf_heard: UInt32 = 0  # messages the bus brought (a radio with a range brings only those sent in range)


class Event(Struct, frozen=True, omit_defaults=True):
    """One thing that happened, for the run summary and the trace."""

    tick: UInt32
    kind: EventKind
    creature: Name
    object: Name | None = None
    helper: Name | None = None
    by: Name | None = None
    hops: UInt16 | None = None
    reason: str | None = None
    other: Name | None = None
    x: Int16 | None = None
    y: Int16 | None = None
    # A space map's events (omitted otherwise): the entry's radius, the tick it was seen, the message it came
    # from, and a planned path's waypoints.
    size: UInt16 | None = None
    seen: UInt32 | None = None
    cause: MsgId | None = None
    path: list[tuple[Int16, Int16]] | None = None


class Hello(Msg, frozen=True, tag="hello"):
    """A creature ready for ticks (its subscribers are declared)."""

    kind: CreatureKind
    pid: UInt32 = 0


class Act(Msg, frozen=True, tag="act"):
    """A creature's actions for its tick, and the end-of-tick marker of its RF."""

    heading: Degrees | None = None
    speed: Int16 = 0
    arm: ArmCommand | None = None
    sense: list[SenseRequest] = []
    rf_count: UInt32 = 0
    delivered: list[MsgId] = []
    events: list[Event] = []
    counters: Counters = Counters()
    ops: UInt32 = 0
    state_bytes: UInt32 = 0
    plan: str = ""
    rf_kinds: list[str] = []


class TaskResult(Struct, frozen=True):
    """How one task ended."""

    creature: Name
    kind: str
    target: str
    status: str
    ticks: UInt32 = 0
    reason: str = ""
    by: Name | None = None  # carried on by another creature (the handover protocol): the last carrier
    handovers: UInt16 = 0


class Bye(Msg, frozen=True, tag="bye"):
    """A creature leaving; its final counters."""

    counters: Counters = Counters()
    peak_rss_kb: UInt32 = 0
    cpu_ms: UInt32 = 0  # user and system CPU the process used, in milliseconds
    # Its proportional set size as it leaves: the RSS with each shared page (Zenoh's library, the fork
    # server's imports) divided among the processes sharing it, so N processes cost N times this (0: unknown).
    pss_kb: UInt32 = 0
    # CPU from its first step to its run's end: a tick's cost without the start-up (opening the session,
    # building the persona) and the leaving that cpu_ms also counts, which are most of it in a short run.
    ticking_cpu_ms: UInt32 = 0


ActMsg = Hello | Act | Bye
