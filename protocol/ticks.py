"""World to creature: the tick that opens each step, with every observation in it, and the run's end."""

from __future__ import annotations

from msgspec import Raw, Struct

from protocol.control import Command
from protocol.envelope import Msg
from protocol.wire import Degrees, Int16, Name, UInt16, UInt32

__all__ = [
    "ObsMsg",
    "Observation",
    "Ping",
    "RunEnd",
    "SentCount",
    "Tick",
    "TickMsg",
    "VisionResult",
]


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
