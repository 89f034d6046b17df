"""One tick of the brain at work: the context it rewrites, the output it builds, and what a locate hands its task."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeVar

import msgspec
from msgspec import Struct

from coop_actors.behaviours.memory import Memory
from coop_actors.behaviours.persona import Persona
from coop_actors.behaviours.tunables import BEHAVIOUR_RESERVE, COST_RF_BASE, SEND_RESERVE
from protocol.messages import (
    ArmCommand,
    Chirp,
    Event,
    EventKind,
    HelpCancel,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpProgress,
    HelpRequest,
    LocateReply,
    LocateRequest,
    MapReport,
    MsgId,
    Observation,
    RfMsg,
    SenseRequest,
    TaskNote,
)

__all__ = ["Ctx", "Outcome", "Output", "msg_id"]


class Output(Struct, frozen=True):
    """What the brain decided for one tick."""

    heading: int | None
    speed: int
    arm: ArmCommand | None
    sense: list[SenseRequest]
    rf: list[RfMsg]
    events: list[Event]
    plan: str
    ops: int
    deferred: int  # inbox messages left waiting for the next tick
    dropped: int = 0  # waiting messages dropped this tick, the oldest first (past MAX_DEFERRED)
    degraded: bool = False  # the plan could not be afforded: survival only, else the last heading slowed
    upkeep_waited: bool = False  # protocol upkeep (hop and help timers) was cut short by the ops budget
    cut: bool = False  # the ops budget cut some stage short this tick


class Outcome(Struct, frozen=True):
    """The end of one of this creature's own locate requests, handed to its task within the tick."""

    key: int
    found: bool
    object: str | None = None
    x: int = 0
    y: int = 0
    by: str | None = None
    hops: int = 0
    reason: str = ""
    held: bool = False


def msg_id(msg: RfMsg) -> MsgId:
    """The id naming one RF message."""
    return MsgId(msg.sender, msg.inc, msg.seq)


M = TypeVar(
    "M",
    Chirp,
    LocateRequest,
    LocateReply,
    HelpRequest,
    HelpClaim,
    HelpConfirm,
    HelpProgress,
    HelpDone,
    HelpCancel,
    TaskNote,
    MapReport,
)


class Ctx:
    """One tick's working state: the memory being rewritten and the output being built."""

    __slots__ = (
        "arm",
        "budget",
        "cut",
        "degraded",
        "dropped",
        "events",
        "heading",
        "inbox_limit",
        "mem",
        "obs",
        "ops",
        "outcomes",
        "p",
        "plan",
        "rf",
        "roster",
        "sense",
        "speed",
        "unsent",
        "upkeep_waited",
    )

    def __init__(
        self,
        obs: Observation,
        roster: Sequence[str],
        memory: Memory,
        persona: Persona,
        budget: int,
        inbox_limit: int | None = None,
        unsent: frozenset[int] = frozenset(),
    ) -> None:
        self.obs = obs
        self.unsent = unsent  # seqs of this creature's own messages its radio still holds back (RF budget)
        self.roster = sorted(set(roster) | {persona.name})
        self.mem = memory
        self.p = persona
        self.budget = budget
        self.inbox_limit = inbox_limit
        self.ops = 0
        self.cut = False
        self.degraded = False
        self.upkeep_waited = False
        self.dropped = 0
        self.heading: int | None = None
        self.speed = 0
        self.arm: ArmCommand | None = None
        self.sense: list[SenseRequest] = []
        self.rf: list[RfMsg] = []
        self.events: list[Event] = []
        self.plan = "idle"
        self.outcomes: list[Outcome] = []

    @property
    def me(self) -> str:
        """This creature's name."""
        return self.p.name

    @property
    def now(self) -> int:
        """The tick being decided."""
        return self.obs.tick

    @property
    def xy(self) -> tuple[int, int]:
        """Where odometry says the creature is."""
        return (self.obs.x, self.obs.y)

    def charge(self, ops: int) -> None:
        """Spend ops from the tick's budget."""
        self.ops += ops

    @property
    def behaviour_reserve(self) -> int:
        """Ops the inbox leaves for upkeep, survival, the plan and sending."""
        return min(BEHAVIOUR_RESERVE, self.budget // 4)

    @property
    def send_reserve(self) -> int:
        """Ops upkeep and the plan leave for the sending stage."""
        return min(SEND_RESERVE, self.budget // 8)

    def affords(self, ops: int, keep: int = 0) -> bool:
        """Whether ops more fit in the tick's budget with `keep` left over for later stages; notes a cut if not."""
        if self.ops + ops + keep <= self.budget:
            return True
        self.cut = True
        return False

    def update(self, **changes: Any) -> None:
        """Replace fields of the memory being written."""
        self.mem = msgspec.structs.replace(self.mem, **changes)

    def set_task(self, **changes: Any) -> None:
        """Replace fields of the current task (no-op without one)."""
        if self.mem.task is not None:
            self.update(task=msgspec.structs.replace(self.mem.task, **changes))

    def send(self, cls: type[M], **fields: Any) -> M:
        """Build one RF message with this creature's envelope and the next seq, and queue it."""
        msg = cls(
            run=self.p.run, sender=self.p.name, inc=self.p.inc, seq=self.mem.next_seq, tick=self.obs.tick, **fields
        )
        self.update(next_seq=self.mem.next_seq + 1)
        self.charge(COST_RF_BASE)  # its bytes are charged when the sending stage encodes them
        self.rf.append(msg)
        return msg

    def event(self, kind: EventKind, **fields: Any) -> None:
        """Record one event of this tick."""
        self.events.append(Event(tick=self.obs.tick, kind=kind, creature=self.p.name, **fields))
