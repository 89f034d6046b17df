"""Commands from outside the creatures: the operator's to the world, the world's process faults to the launcher."""

from __future__ import annotations

from typing import Annotated, Literal

from msgspec import Meta, Struct

from protocol.envelope import Msg
from protocol.wire import Degrees, Int16, Name, UInt16, UInt32

__all__ = [
    "AddObstacle",
    "CmdMsg",
    "CmdReply",
    "Command",
    "Continue",
    "FaultCommand",
    "Heal",
    "KillCreature",
    "MoveObject",
    "MoveTo",
    "Pause",
    "ProcDone",
    "ProcMsg",
    "ProcRequest",
    "RemoveObject",
    "RestartCreature",
    "Retrieve",
    "SetFaults",
    "SetRobotFaults",
    "Sleep",
    "StartPartition",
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


# Faults changed live. The world applies each at the tick it opens next, and from then on every tick carries
# the changed plan, so every receiver's injector and the world's RF ledger switch at the same tick.

Probability = Annotated[float, Meta(ge=0.0, le=1.0)]
Ticks = Annotated[int, Meta(ge=1, le=1_000_000)]


class SetFaults(Msg, frozen=True, tag="set_faults"):
    """Operator: every link's loss, latency (lo..hi ticks), duplication and reordering from the next tick on."""

    loss: Probability = 0.0
    latency_lo: Annotated[int, Meta(ge=1, le=1000)] = 1
    latency_hi: Annotated[int, Meta(ge=1, le=1000)] = 1
    dup: Probability = 0.0
    reorder: Probability = 0.0


class StartPartition(Msg, frozen=True, tag="partition"):
    """Operator: groups that cannot hear each other for the next `ticks` ticks (oneway: only the first is cut)."""

    groups: list[list[Name]]
    ticks: Ticks
    oneway: bool = False


class Heal(Msg, frozen=True, tag="heal"):
    """Operator: end every partition in force."""


class KillCreature(Msg, frozen=True, tag="kill"):
    """Operator: SIGKILL a creature's process; the world treats it as a scheduled kill."""

    creature: Name


class RestartCreature(Msg, frozen=True, tag="restart"):
    """Operator: start a new incarnation of a creature (a live one is killed first)."""

    creature: Name


class SetRobotFaults(Msg, frozen=True, tag="set_robot"):
    """Operator: the creatures' robot faults from the next tick on, in place of the run's (``--robot`` specs)."""

    specs: list[Annotated[str, Meta(max_length=400)]] = []


class Pause(Msg, frozen=True, tag="pause"):
    """Operator: hold the whole co-op after the tick under way (the paper's menu stops every creature's process)."""


class Continue(Msg, frozen=True, tag="continue"):
    """Operator: let a paused co-op go on (the paper's Start/Continue Creature)."""


FaultCommand = SetFaults | SetRobotFaults | StartPartition | Heal | KillCreature | RestartCreature
Command = (
    Retrieve
    | MoveTo
    | Sleep
    | Wakeup
    | MoveObject
    | AddObstacle
    | RemoveObject
    | SetFaults
    | StartPartition
    | SetRobotFaults
    | Heal
    | KillCreature
    | RestartCreature
    | Pause
    | Continue
)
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
