"""Commands from outside the creatures: the operator's to the world, the world's process faults to the launcher."""

from __future__ import annotations

from typing import Literal

from msgspec import Struct

from protocol.envelope import Msg
from protocol.wire import Degrees, Int16, Name, UInt16, UInt32

__all__ = [
    "AddObstacle",
    "CmdMsg",
    "CmdReply",
    "Command",
    "MoveObject",
    "MoveTo",
    "ProcDone",
    "ProcMsg",
    "ProcRequest",
    "RemoveObject",
    "Retrieve",
    "Sleep",
    "Wakeup",
]


# ---------------------------------------------------------------- operator -> world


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
