"""RF messages, creature to creature: the chirp, the locate chain, `:help-with obstacle` and task handover."""

from __future__ import annotations

from protocol.envelope import Msg, MsgId
from protocol.wire import Int16, Name, UInt16, UInt32

__all__ = [
    "Chirp",
    "HelpCancel",
    "HelpClaim",
    "HelpConfirm",
    "HelpDone",
    "HelpProgress",
    "HelpRequest",
    "LocateReply",
    "LocateRequest",
    "MapReport",
    "RfMsg",
    "TaskNote",
]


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
    held: bool = False  # the beacon saw the found object in some creature's arm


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


class TaskNote(Msg, frozen=True, tag="task_note"):
    """An operator task's heartbeat from the creature carrying it, so that a peer can carry it on if it falls silent.

    (owner, given) names the task: the creature the operator gave it to and the tick it was given. The
    carrier is the sender: the owner, or a peer that adopted it. `done` says the task ended: forget it.
    """

    task: str
    owner: Name
    given: UInt32
    object: Name | None = None
    home_x: Int16 = 0
    home_y: Int16 = 0
    goal_x: Int16 = 0
    goal_y: Int16 = 0
    done: bool = False
    at_x: Int16 | None = None  # where its object was last known: its carrier's target, or the carrier's arm
    at_y: Int16 | None = None


class MapReport(Msg, frozen=True, tag="map_report"):
    """What moved, from where to where: a space map's broadcast (the paper's "results of the retrievals").

    `what` says how: "delivered" (towed home and let go), "dropped" (let go on the way, or it slipped),
    "moved" (towed out of someone's way), "seen" (a beacon saw it somewhere new). `seen` is the tick the
    sender last knew it at its new place; a map takes a report only if it is newer than what it holds.
    """

    object: Name
    from_x: Int16
    from_y: Int16
    to_x: Int16
    to_y: Int16
    what: str = "moved"
    size: UInt16 = 0  # its radius as the sender knows it (0: unknown)
    seen: UInt32 = 0


RfMsg = (
    Chirp
    | LocateRequest
    | LocateReply
    | HelpRequest
    | HelpClaim
    | HelpConfirm
    | HelpProgress
    | HelpDone
    | HelpCancel
    | TaskNote
    | MapReport
)
