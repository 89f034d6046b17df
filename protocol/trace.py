"""Trace-only messages: fault decisions, world frames and the checkers' verdicts."""

from __future__ import annotations

from msgspec import Struct

from protocol.acts import Event
from protocol.control import Command
from protocol.envelope import Msg, MsgId
from protocol.faults import FaultPlan
from protocol.poses import BodyPose, ObjectPose
from protocol.ticks import RunEnd
from protocol.wire import Name, UInt16, UInt32

__all__ = [
    "BodyPose",
    "FaultDecisions",
    "FaultItem",
    "ObjectPose",
    "TraceMsg",
    "Verdict",
    "Verdicts",
    "WorldFrame",
]


class FaultItem(Struct, frozen=True, array_like=True):
    """One injector decision: a message, when it was sent, and the ticks it is due (none: dropped)."""

    msg: MsgId
    kind: str
    sent_tick: UInt32
    due: list[UInt32]
    cause: str


class FaultDecisions(Msg, frozen=True, tag="faults"):
    """A receiver's injector decisions made during one tick (trace only)."""

    receiver: Name
    items: list[FaultItem] = []


class WorldFrame(Msg, frozen=True, tag="frame"):
    """The world after a step: poses, grasps, events, and the running digest."""

    radius: UInt16
    bodies: list[BodyPose] = []
    objects: list[ObjectPose] = []
    events: list[Event] = []
    digest: str = ""
    plans: dict[str, str] = {}
    faults: FaultPlan | None = None  # the run's fault plan, on the frame of a tick an operator changed it live
    acted: dict[str, int] = {}  # creature -> the tick of the act the step applied (its own, unless a bug)
    commands: list[Command] = []  # the operator's live commands the world took as the tick opened, in order


class Verdict(Struct, frozen=True, array_like=True):
    """One failed check: which checker, at which tick, what was wrong."""

    checker: str
    tick: UInt32
    detail: str


class Verdicts(Msg, frozen=True, tag="verdicts"):
    """The world's checkers at the end of a run (an empty list: every check passed)."""

    outcome: str
    checked: dict[str, UInt32] = {}
    failed: list[Verdict] = []


TraceMsg = FaultDecisions | WorldFrame | RunEnd | Verdicts
