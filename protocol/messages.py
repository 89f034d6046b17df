"""Every message on the bus: frozen, tagged msgspec Structs, one union per topic.

Every message starts with the envelope (run, sender, inc, seq, tick). Fields added
later get defaults and go last, so old readers keep decoding new writers.

The messages live in rooms by channel (envelope, rf, ticks, acts, control, trace, and the
kinds they share); this module is their one public face: code outside protocol imports from here.
"""

from __future__ import annotations

from protocol.acts import Act, ActMsg, ArmCommand, Bye, Counters, Event, Hello, SenseRequest, TaskResult
from protocol.control import (
    AddObstacle,
    CmdMsg,
    CmdReply,
    Command,
    MoveObject,
    MoveTo,
    ProcDone,
    ProcMsg,
    ProcRequest,
    RemoveObject,
    Retrieve,
    Sleep,
    Wakeup,
)
from protocol.envelope import Msg, MsgId
from protocol.kinds import CreatureKind, EventKind
from protocol.rf import (
    Chirp,
    HelpCancel,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpProgress,
    HelpRequest,
    LocateReply,
    LocateRequest,
    RfMsg,
)
from protocol.ticks import Link, Observation, ObsMsg, Ping, RunEnd, SentCount, Tick, TickMsg, TowPing, VisionResult
from protocol.trace import BodyPose, FaultDecisions, FaultItem, ObjectPose, TraceMsg, Verdict, Verdicts, WorldFrame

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
    "CreatureKind",
    "Event",
    "EventKind",
    "FaultDecisions",
    "FaultItem",
    "Hello",
    "HelpCancel",
    "HelpClaim",
    "HelpConfirm",
    "HelpDone",
    "HelpProgress",
    "HelpRequest",
    "Link",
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
    "TowPing",
    "TraceMsg",
    "Verdict",
    "Verdicts",
    "VisionResult",
    "Wakeup",
    "WorldFrame",
]
