"""What the page may ask of a run, checked before anything is sent (pure).

The page sends JSON; `parse_client` decodes it against a closed set of message shapes and
`order_of` checks a control against what the view knows of the run (its creatures, objects,
work area and whether it has ended). Only an order that passes becomes a wire command: the same
operator command ``coop cmd`` and ``coop world`` send (a kill or restart too: the world carries it
out as it does a scheduled one). Everything refused raises `ControlError` with a reason the
server counts and a message the page shows.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal

import msgspec
from msgspec import Struct

from protocol.errors import CoopError, KeySchemeError, ScenarioError
from protocol.keys import check_name
from protocol.messages import (
    AddObstacle,
    Command,
    Continue,
    Heal,
    KillCreature,
    MoveObject,
    MoveTo,
    Pause,
    RemoveObject,
    RestartCreature,
    Retrieve,
    SetFaults,
    SetRobotFaults,
    Sleep,
    StartPartition,
    Wakeup,
)
from protocol.notation import parse_groups, parse_link_faults
from protocol.robot_notation import parse_robot_specs

__all__ = [
    "OPS",
    "REPLAY_UNSUPPORTED",
    "ClientMsg",
    "Control",
    "ControlError",
    "ControlMsg",
    "Facts",
    "FollowMsg",
    "Order",
    "SeekMsg",
    "order_of",
    "parse_client",
]

MAX_SIZE = 200  # an obstacle bigger than this would not fit between the paper's creatures anyway
SHAPES = ("cylinder", "block", "triangle")


class ControlError(CoopError):
    """A control from the page that is not sent; `reason` is the counter's key, the message the page's text."""

    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


class _Control(Struct, frozen=True, forbid_unknown_fields=True, tag_field="op"):
    """Base of the page's controls."""


class RetrieveCtl(_Control, frozen=True, tag="retrieve"):
    creature: str
    object: str


class MoveCtl(_Control, frozen=True, tag="move"):
    creature: str
    x: float
    y: float


class SleepCtl(_Control, frozen=True, tag="sleep"):
    creature: str


class WakeupCtl(_Control, frozen=True, tag="wakeup"):
    creature: str


class KillCtl(_Control, frozen=True, tag="kill"):
    creature: str


class RestartCtl(_Control, frozen=True, tag="restart"):
    creature: str


class MoveObjectCtl(_Control, frozen=True, tag="move_object"):
    name: str
    x: float
    y: float


class AddObstacleCtl(_Control, frozen=True, tag="add_obstacle"):
    shape: str
    size: float
    x: float
    y: float
    name: str = ""


class RemoveCtl(_Control, frozen=True, tag="remove"):
    name: str


class FaultsCtl(_Control, frozen=True, tag="faults"):
    """Every link's faults from the next tick on; an empty field is none of that fault."""

    loss: str = ""
    latency: str = ""
    dup: str = ""
    reorder: str = ""


class RobotCtl(_Control, frozen=True, tag="robot"):
    """The creatures' robot faults from the next tick on: ``;``-separated ``--robot`` specs (empty: none)."""

    spec: str = ""


class PartitionCtl(_Control, frozen=True, tag="partition"):
    """Groups (``b1,b2/r1,r2[:oneway]``) that cannot hear each other for the next `ticks` ticks."""

    spec: str
    ticks: int = 100


class HealCtl(_Control, frozen=True, tag="heal"):
    """End every partition in force."""


class PauseCtl(_Control, frozen=True, tag="pause"):
    """Hold the whole co-op after the tick under way."""


class ContinueCtl(_Control, frozen=True, tag="continue"):
    """Let a paused co-op go on (the paper's Start/Continue)."""


Control = (
    RetrieveCtl
    | MoveCtl
    | SleepCtl
    | WakeupCtl
    | KillCtl
    | RestartCtl
    | MoveObjectCtl
    | AddObstacleCtl
    | RemoveCtl
    | FaultsCtl
    | PartitionCtl
    | HealCtl
    | RobotCtl
    | PauseCtl
    | ContinueCtl
)
OPS = tuple(str(c.__struct_config__.tag) for c in Control.__args__)


class ControlMsg(Struct, frozen=True, forbid_unknown_fields=True, tag_field="type", tag="control"):
    """The page asking for a control; the reply names its id."""

    control: Control
    id: int = 0


class SeekMsg(Struct, frozen=True, forbid_unknown_fields=True, tag_field="type", tag="seek"):
    """A replay's page asking for the scene of one tick."""

    tick: int
    id: int = 0


class FollowMsg(Struct, frozen=True, forbid_unknown_fields=True, tag_field="type", tag="follow"):
    """A live page's selected creature, whose rings and vision the view then follows (None: none)."""

    creature: str | None = None
    id: int = 0


ClientMsg = ControlMsg | SeekMsg | FollowMsg
_client = msgspec.json.Decoder(ClientMsg)

MAX_MESSAGE = 4096  # bytes: the biggest control is a few dozen


def parse_client(text: str | bytes) -> ClientMsg:
    """Decode one message from the page, or raise ControlError("malformed") naming what is wrong."""
    if len(text) > MAX_MESSAGE:
        raise ControlError("malformed", f"a message of {len(text)} bytes is over the {MAX_MESSAGE} a control may have")
    try:
        return _client.decode(text)
    except msgspec.DecodeError as exc:  # ValidationError too: a wrong type, a missing field, an unknown op
        raise ControlError("malformed", f"not a control the view knows: {exc}") from None


REPLAY_UNSUPPORTED: dict[str, str] = {op: "this is a replay of a recorded run: nothing can be sent to it" for op in OPS}


@dataclass(frozen=True, slots=True)
class Facts:
    """What the view knows of the run when a control comes in."""

    run: str
    tick: int
    radius: float
    creatures: Mapping[str, bool]  # name -> alive (not killed, not gone)
    objects: Mapping[str, float]  # name -> circumradius
    ended: str | None = None  # the outcome, once the run has ended
    unsupported: Mapping[str, str] = field(default_factory=dict)  # op -> why it cannot be sent here


@dataclass(frozen=True, slots=True)
class Order:
    """A checked control as it goes on the bus: an operator command."""

    text: str
    command: Command


def _creature(facts: Facts, name: str) -> str:
    if name not in facts.creatures:
        known = ", ".join(sorted(facts.creatures)) or "none"
        raise ControlError("unknown_creature", f"no creature named {name!r} in run {facts.run} (creatures: {known})")
    return name


def _object(facts: Facts, name: str) -> str:
    if name not in facts.objects:
        known = ", ".join(sorted(facts.objects)) or "none"
        raise ControlError("unknown_object", f"no object named {name!r} in run {facts.run} (objects: {known})")
    return name


def _point(facts: Facts, x: float, y: float, extent: float = 0.0) -> tuple[int, int]:
    """(x, y) rounded to whole units, once it lies inside the work area (with extent: all of it)."""
    if not (math.isfinite(x) and math.isfinite(y)):
        raise ControlError("bad_value", f"({x}, {y}) is not a point")
    if math.hypot(x, y) + extent > facts.radius:
        what = f"({x:g}, {y:g})" if not extent else f"an object of extent {extent:g} at ({x:g}, {y:g})"
        raise ControlError("outside_area", f"{what} is outside the work area of radius {facts.radius:g}")
    return round(x), round(y)


def _new_name(facts: Facts, name: str) -> str:
    if not name:
        n = 1
        while f"Obstacle{n}" in facts.objects or f"Obstacle{n}" in facts.creatures:
            n += 1
        return f"Obstacle{n}"
    try:
        check_name(name)
    except KeySchemeError as exc:
        raise ControlError("bad_name", str(exc)) from None
    if name in facts.objects or name in facts.creatures:
        raise ControlError("bad_name", f"name {name!r} is already used in run {facts.run}")
    return name


def _extent(shape: str, size: float) -> float:
    """How far an object reaches from its centre (the world checks the exact outline)."""
    return size * math.sqrt(2.0) if shape == "block" else size


def _faults(c: FaultsCtl, env: dict[str, Any]) -> Order:
    try:
        f = parse_link_faults(c.loss, c.latency, c.dup, c.reorder)
    except ScenarioError as exc:
        raise ControlError("bad_value", str(exc)) from None
    lat = f"{f['latency_lo']}..{f['latency_hi']}"
    text = f"faults loss={f['loss']:g} latency={lat} dup={f['dup']:g} reorder={f['reorder']:g}"
    return Order(text, SetFaults(**env, **f))


def _robot(c: RobotCtl, facts: Facts, env: dict[str, Any]) -> Order:
    specs = [s.strip() for s in c.spec.split(";") if s.strip() and s.strip() != "none"]
    try:
        parse_robot_specs(specs, names=facts.creatures)
    except ScenarioError as exc:
        raise ControlError("bad_value", str(exc)) from None
    return Order("robot " + (";".join(specs) or "none"), SetRobotFaults(**env, specs=specs))


def _partition(c: PartitionCtl, facts: Facts, env: dict[str, Any]) -> Order:
    try:
        groups, oneway = parse_groups(c.spec)
    except ScenarioError as exc:
        raise ControlError("bad_value", str(exc)) from None
    for name in (n for g in groups for n in g):
        _creature(facts, name)
    if not 1 <= c.ticks <= 1_000_000:
        raise ControlError("bad_value", f"a partition of {c.ticks} ticks: it lasts 1 to 1000000")
    cmd = StartPartition(**env, groups=groups, ticks=c.ticks, oneway=oneway)
    return Order(f"partition {c.spec} for {c.ticks} ticks", cmd)


def order_of(c: Control, facts: Facts, seq: int) -> Order:
    """The order a control stands for, or ControlError when it names what is not there or cannot be done."""
    op = str(c.__struct_config__.tag)
    if facts.ended is not None:
        raise ControlError("run_ended", f"run {facts.run} has ended ({facts.ended}); nothing reaches it any more")
    if op in facts.unsupported:
        raise ControlError("unsupported", f"{op}: {facts.unsupported[op]}")
    env: dict[str, Any] = {"run": facts.run, "sender": "operator", "inc": 0, "seq": seq % 65536, "tick": facts.tick}
    if isinstance(c, RetrieveCtl):
        cmd: Command = Retrieve(**env, creature=_creature(facts, c.creature), object=_object(facts, c.object))
        return Order(f"retrieve {c.creature} {c.object}", cmd)
    if isinstance(c, MoveCtl):
        x, y = _point(facts, c.x, c.y)
        return Order(f"move {c.creature} to ({x}, {y})", MoveTo(**env, creature=_creature(facts, c.creature), x=x, y=y))
    if isinstance(c, SleepCtl):
        return Order(f"sleep {c.creature}", Sleep(**env, creature=_creature(facts, c.creature)))
    if isinstance(c, WakeupCtl):
        return Order(f"wakeup {c.creature}", Wakeup(**env, creature=_creature(facts, c.creature)))
    if isinstance(c, KillCtl):
        if not facts.creatures[_creature(facts, c.creature)]:
            raise ControlError("not_alive", f"{c.creature} is not alive in run {facts.run}")
        return Order(f"kill {c.creature}", KillCreature(**env, creature=c.creature))
    if isinstance(c, RestartCtl):
        return Order(f"restart {c.creature}", RestartCreature(**env, creature=_creature(facts, c.creature)))
    if isinstance(c, FaultsCtl):
        return _faults(c, env)
    if isinstance(c, PartitionCtl):
        return _partition(c, facts, env)
    if isinstance(c, HealCtl):
        return Order("heal every partition", Heal(**env))
    if isinstance(c, RobotCtl):
        return _robot(c, facts, env)
    if isinstance(c, PauseCtl | ContinueCtl):
        return Order(op, Pause(**env) if isinstance(c, PauseCtl) else Continue(**env))
    if isinstance(c, MoveObjectCtl):
        x, y = _point(facts, c.x, c.y, facts.objects[_object(facts, c.name)])
        return Order(f"move {c.name} to ({x}, {y})", MoveObject(**env, name=c.name, x=x, y=y))
    if isinstance(c, AddObstacleCtl):
        if c.shape not in SHAPES:
            raise ControlError("bad_value", f"shape {c.shape!r} is not one of {', '.join(SHAPES)}")
        if not (math.isfinite(c.size) and 1 <= c.size <= MAX_SIZE):
            raise ControlError("bad_value", f"size {c.size:g} must be between 1 and {MAX_SIZE}")
        name, size = _new_name(facts, c.name), round(c.size)
        x, y = _point(facts, c.x, c.y, _extent(c.shape, size))
        shape: Literal["cylinder", "block", "triangle"] = c.shape  # type: ignore[assignment]  # checked above
        cmd = AddObstacle(**env, name=name, shape=shape, size=size, x=x, y=y)
        return Order(f"add {c.shape} {name} at ({x}, {y})", cmd)
    if isinstance(c, RemoveCtl):
        return Order(f"remove {c.name}", RemoveObject(**env, name=_object(facts, c.name)))
    raise ControlError("unsupported", f"{op}: not something the view can send")
