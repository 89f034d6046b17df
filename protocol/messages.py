"""Every message on the bus: frozen, tagged msgspec Structs, one union per topic.

Every message starts with the envelope (run, sender, inc, seq, tick). Fields added
later get defaults and go last, so old readers keep decoding new writers.
"""

from __future__ import annotations

from typing import Literal

from msgspec import Raw, Struct

from protocol.wire import Degrees, Int16, Name, RunId, UInt16, UInt32

__all__ = [
    "Act",
    "ActMsg",
    "AddObstacle",
    "ArmCommand",
    "BodyPose",
    "Bye",
    "Chirp",
    "CmdMsg",
    "CmdReply",
    "Command",
    "Counters",
    "Event",
    "FaultDecisions",
    "FaultItem",
    "Hello",
    "HelpCancel",
    "HelpClaim",
    "HelpConfirm",
    "HelpDone",
    "HelpProgress",
    "HelpRequest",
    "LocateReply",
    "LocateRequest",
    "MoveObject",
    "MoveTo",
    "Msg",
    "MsgId",
    "ObjectPose",
    "ObsMsg",
    "Observation",
    "Ping",
    "ProcDone",
    "ProcMsg",
    "ProcRequest",
    "RemoveObject",
    "Retrieve",
    "RfMsg",
    "RunEnd",
    "SenseRequest",
    "SentCount",
    "Sleep",
    "TaskResult",
    "Tick",
    "TickMsg",
    "TraceMsg",
    "Verdict",
    "Verdicts",
    "VisionResult",
    "Wakeup",
    "WorldFrame",
]


class Msg(Struct, frozen=True, tag=True, omit_defaults=True):
    """The envelope every message carries."""

    run: RunId
    sender: Name
    inc: UInt16
    seq: UInt32
    tick: UInt32


class MsgId(Struct, frozen=True, array_like=True):
    """Names one message: who sent it, in which incarnation, with which seq."""

    sender: Name
    inc: UInt16
    seq: UInt32

    def __str__(self) -> str:
        return f"{self.sender}.{self.inc}.{self.seq}"


# ---------------------------------------------------------------- RF (creature <-> creature)


class Chirp(Msg, frozen=True, tag="chirp"):
    """A wanderer announcing where it is; the minimal creature's only traffic."""

    x: Int16
    y: Int16


class LocateRequest(Msg, frozen=True, tag="locate_req"):
    """One hop of the paper's single request thread: `to` locates or passes it on."""

    to: Name
    origin: Name
    object: Name | None = None
    at_x: Int16 | None = None
    at_y: Int16 | None = None
    visited: list[Name] = []
    hops: UInt16 = 1
    cause: MsgId | None = None
    exclude: Name | None = None  # an object that is not the answer (the helped creature's own tow)


class LocateReply(Msg, frozen=True, tag="locate_reply"):
    """The answer to a LocateRequest, sent back one hop along the chain."""

    to: Name
    cause: MsgId
    found: bool
    object: Name | None = None
    x: Int16 = 0
    y: Int16 = 0
    by: Name | None = None
    hops: UInt16 = 0
    reason: str = ""


class HelpRequest(Msg, frozen=True, tag="help_req"):
    """`:help-with obstacle`: an obstacle near (x, y) blocks the sender."""

    episode: UInt16
    x: Int16
    y: Int16
    tow: Name | None = None  # what the sender holds: never the obstacle to pull away


class HelpClaim(Msg, frozen=True, tag="help_claim"):
    """A free retriever offering to take a help request."""

    to: Name
    episode: UInt16
    cause: MsgId


class HelpConfirm(Msg, frozen=True, tag="help_confirm"):
    """The helped creature naming the one helper it accepts for an episode."""

    helper: Name
    episode: UInt16
    cause: MsgId


class HelpProgress(Msg, frozen=True, tag="help_progress"):
    """The helper's heartbeat while it works, so silence can be noticed."""

    to: Name
    episode: UInt16
    phase: str = ""


class HelpDone(Msg, frozen=True, tag="help_done"):
    """Tell the helped creature to clear blocking-obstacles and help-is-on-the-way."""

    to: Name
    episode: UInt16
    success: bool = True
    object: Name | None = None
    cause: MsgId | None = None


class HelpCancel(Msg, frozen=True, tag="help_cancel"):
    """The helped creature withdrawing an episode (it got free or gave up)."""

    episode: UInt16
    helper: Name | None = None


RfMsg = (
    Chirp | LocateRequest | LocateReply | HelpRequest | HelpClaim | HelpConfirm | HelpProgress | HelpDone | HelpCancel
)

# ---------------------------------------------------------------- world -> creature


class SentCount(Struct, frozen=True, array_like=True):
    """How many RF messages one incarnation had sent when the world closed a tick."""

    sender: Name
    inc: UInt16
    count: UInt32


class Ping(Struct, frozen=True, array_like=True):
    """The proximity ring's answer: angle to the nearest obstruction and its distance."""

    angle: Degrees
    distance: UInt16


class VisionResult(Struct, frozen=True):
    """Answer of `:locate` or `:identify-object-at`, computed by the world."""

    request: str
    found: bool
    object: Name | None = None
    x: Int16 = 0
    y: Int16 = 0
    reason: str = ""
    obstructed_by: list[Name] = []


class Retrieve(Msg, frozen=True, tag="retrieve"):
    """Operator: creature retrieves object."""

    creature: Name
    object: Name


class MoveTo(Msg, frozen=True, tag="move_to"):
    """Operator: creature goes to (x, y) and returns."""

    creature: Name
    x: Int16
    y: Int16


class Sleep(Msg, frozen=True, tag="sleep"):
    """Operator: creature ignores tasks until woken."""

    creature: Name


class Wakeup(Msg, frozen=True, tag="wakeup"):
    """Operator: creature takes tasks again."""

    creature: Name


class MoveObject(Msg, frozen=True, tag="move_object"):
    """Operator: put an object somewhere else."""

    name: Name
    x: Int16
    y: Int16


class AddObstacle(Msg, frozen=True, tag="add_obstacle"):
    """Operator: drop a new object into the work area."""

    name: Name
    shape: Literal["cylinder", "block", "triangle"]
    size: UInt16
    x: Int16
    y: Int16
    heading: Degrees = 0


class RemoveObject(Msg, frozen=True, tag="remove_object"):
    """Operator: take an object out of the work area."""

    name: Name


Command = Retrieve | MoveTo | Sleep | Wakeup | MoveObject | AddObstacle | RemoveObject
CmdMsg = Command


class CmdReply(Struct, frozen=True, tag="cmd_reply"):
    """The world's answer to an operator command."""

    ok: bool
    tick: UInt32 = 0
    error: str = ""


class Observation(Msg, frozen=True, tag="obs"):
    """What one creature senses at the start of a tick (odometry, ring, vision, commands)."""

    x: Int16
    y: Int16
    heading: Degrees
    speed: Int16
    moved: bool = False
    arm_extended: bool = False
    arm_direction: Degrees = 0
    holding: Name | None = None
    proximity: Ping | None = None
    vision: list[VisionResult] = []
    commands: list[Command] = []
    grasp: str = ""


ObsMsg = Observation


class Tick(Msg, frozen=True, tag="tick"):
    """The world opening tick `tick`: the RF manifest, the roster, and every creature's observation.

    Receivers hold every message named in `sent` before acting. All observations travel
    in this one message because each Zenoh put costs the world tens of microseconds; each
    entry is an encoded Observation left undecoded (Raw), so a creature decodes only its own.
    """

    sent: list[SentCount] = []
    roster: list[Name] = []
    obs: dict[str, Raw] = {}


class RunEnd(Msg, frozen=True, tag="run_end"):
    """The world closing the run; creatures say Bye and exit."""

    outcome: str = "done"


TickMsg = Tick | RunEnd

# ---------------------------------------------------------------- creature -> world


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
    """A creature's cumulative counters, reported with every act."""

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


class Event(Struct, frozen=True, omit_defaults=True):
    """One thing that happened, for the run summary and the trace."""

    tick: UInt32
    kind: str
    creature: Name
    object: Name | None = None
    helper: Name | None = None
    by: Name | None = None
    hops: UInt16 | None = None
    reason: str | None = None
    other: Name | None = None
    x: Int16 | None = None
    y: Int16 | None = None


class Hello(Msg, frozen=True, tag="hello"):
    """A creature ready for ticks (its subscribers are declared)."""

    kind: str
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


class Bye(Msg, frozen=True, tag="bye"):
    """A creature leaving; its final counters."""

    counters: Counters = Counters()
    peak_rss_kb: UInt32 = 0


ActMsg = Hello | Act | Bye

# ---------------------------------------------------------------- world <-> launcher


class ProcRequest(Msg, frozen=True, tag="proc_req"):
    """The world asking the launcher to kill or restart a creature process."""

    action: Literal["kill", "restart"]
    creature: Name
    new_inc: UInt16 = 0


class ProcDone(Msg, frozen=True, tag="proc_done"):
    """The launcher confirming a process fault was carried out."""

    action: Literal["kill", "restart"]
    creature: Name
    ok: bool = True
    pid: UInt32 = 0


ProcMsg = ProcRequest | ProcDone

# ---------------------------------------------------------------- trace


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


class BodyPose(Struct, frozen=True, array_like=True):
    """A creature's pose in a world frame."""

    name: Name
    x: Int16
    y: Int16
    heading: Degrees
    radius: UInt16
    arm_extended: bool
    arm_direction: Degrees
    holding: Name | None
    alive: bool


class ObjectPose(Struct, frozen=True, array_like=True):
    """An object's pose in a world frame."""

    name: Name
    shape: str
    size: UInt16
    x: Int16
    y: Int16
    heading: Degrees
    held_by: Name | None


class WorldFrame(Msg, frozen=True, tag="frame"):
    """The world after a step: poses, grasps, events, and the running digest."""

    radius: UInt16
    bodies: list[BodyPose] = []
    objects: list[ObjectPose] = []
    events: list[Event] = []
    digest: str = ""
    plans: dict[str, str] = {}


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
