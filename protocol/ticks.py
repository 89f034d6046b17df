"""World to creatures: the tick that opens each step (public), each creature's own observation, and the run's end."""

from __future__ import annotations

from msgspec import Struct

from protocol.control import Command
from protocol.envelope import Msg
from protocol.faults import FaultPlan
from protocol.poses import Link
from protocol.wire import Degrees, Int16, Name, UInt16, UInt32

__all__ = [
    "Link",
    "ObsMsg",
    "Observation",
    "Ping",
    "RunEnd",
    "SentCount",
    "SentRange",
    "Tick",
    "TickMsg",
    "TowPing",
    "VisionResult",
]


class SentCount(Struct, frozen=True, array_like=True):
    """How many RF messages one incarnation had sent when the world closed a tick."""

    sender: Name
    inc: UInt16
    count: UInt32


class SentRange(Struct, frozen=True, array_like=True):
    """Messages first..first+count-1 of one incarnation, sent where the receiver could hear them: it is owed them."""

    sender: Name
    inc: UInt16
    first: UInt32
    count: UInt16


class Ping(Struct, frozen=True, array_like=True):
    """The proximity ring's answer: angle to the nearest obstruction and its distance."""

    angle: Degrees
    distance: UInt16


class TowPing(Struct, frozen=True, array_like=True):
    """The ring's reading about the tow (the paper's :sense "augmented to account for the objects in tow").

    `angle` and `distance` place the obstruction's nearest point from the creature's centre, like a
    Ping; `away` is the direction from that point to the tow's centre, the way the tow gets clear;
    `gap` is how far the tow's surface is from it.
    """

    angle: Degrees
    distance: UInt16
    away: Degrees
    gap: UInt16


class VisionResult(Struct, frozen=True):
    """Answer of `:locate` or `:identify-object-at`, computed by the world."""

    request: str
    found: bool
    object: Name | None = None
    x: Int16 = 0
    y: Int16 = 0
    reason: str = ""
    obstructed_by: list[Name] = []
    held: bool = False  # a found object is in some creature's arm (Table 2 row 4's object-usurped)


class Observation(Msg, frozen=True, tag="obs"):
    """What one creature senses at the start of a tick (odometry, ring, vision, commands).

    The world publishes it on that creature's own key (``world/obs/<creature>``) and nowhere
    else, so no creature process hears where the others are. `to` names the creature it is for.
    """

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
    to: Name | None = None
    tow_proximity: TowPing | None = None
    links: list[Link] = []  # who this creature can hear at this tick: for its radio's injector, not its brain
    # With a radio range, what the world learned was sent since the last tick by those this creature could hear
    # at their send tick: the messages it waits for (the public manifest counts every sender's, heard or not).
    owed: list[SentRange] = []
    # A robot fault: this creature's control loop stalls for `stall` ticks, so its act of this tick reaches the
    # world that much late (the world does not wait for it meanwhile). For its loop, not its brain.
    stall: int = 0


ObsMsg = Observation


class Tick(Msg, frozen=True, tag="tick"):
    """The world opening tick `tick`, heard by every creature: the RF manifest and the roster, nothing private.

    A creature acts on tick t once it holds this, its own Observation of t (on its own key) and
    every message named in `sent`. Until the observations moved to their own keys, a tick
    carried all of them (field `obs`); a decoder of today ignores that field in an old payload.
    """

    sent: list[SentCount] = []
    roster: list[Name] = []
    # The run's fault plan once an operator changed it live (None: the scenario's). Every tick carries it from
    # then on, so a restarted creature knows it too; a change only reaches forward, so the newest plan decides
    # every message, and a receiver decides a message only once it holds the tick it was sent in.
    faults: FaultPlan | None = None


class RunEnd(Msg, frozen=True, tag="run_end"):
    """The world closing the run; creatures say Bye and exit."""

    outcome: str = "done"


TickMsg = Tick | RunEnd
