"""Scenario files (TOML): the work area, objects, creatures, scheduled commands, faults."""

from __future__ import annotations

import math
import tomllib
from typing import Annotated, Any, Literal

import msgspec
from msgspec import Meta, Struct, field

from protocol.errors import ScenarioError
from protocol.faults import RF_KINDS, FaultPlan
from protocol.kinds import CreatureKind
from protocol.wire import Name

__all__ = [
    "CHIRP_EVERY",
    "Budget",
    "CreatureSpec",
    "Navigation",
    "ObjectSpec",
    "OperatorLink",
    "Scenario",
    "ScheduledCommand",
    "Timing",
    "load_scenario",
    "parse_scenario",
]

Coord = Annotated[float, Meta(ge=-30000, le=30000)]
Positive = Annotated[float, Meta(gt=0, le=10000)]


# "reactive": the paper's co-op, detours and help only. "map": a space map shared by broadcast guides the way
# (the paper's future work), with the reactive competences still in charge of safety.
Navigation = Literal["reactive", "map"]

CHIRP_EVERY = 10  # ticks between a wanderer's chirps, unless its scenario says otherwise


class Budget(Struct, frozen=True, forbid_unknown_fields=True):
    """A creature's 16-bit-style budget per tick; what exceeds it waits, degrades or is dropped, and is counted."""

    # Ops charged for the work done: messages decoded and handled, ring readings, plan steps, frames sent.
    ops: Annotated[int, Meta(ge=1, le=10_000_000)] = 4000
    # The encoded memory kept between ticks; the oldest memories are dropped to stay under it. The least
    # allowed is above the largest memory with nothing left to drop, so a memory always fits.
    state_bytes: Annotated[int, Meta(ge=1024, le=64 * 1024 * 1024)] = 512 * 1024
    # RF bytes sent a tick; frames beyond it wait for the next tick.
    rf_bytes: Annotated[int, Meta(ge=16, le=1_000_000)] = 1024
    # RF messages handled a tick; the rest wait, in order, for the next.
    inbox: Annotated[int, Meta(ge=1, le=100_000)] = 256


class ObjectSpec(Struct, frozen=True, forbid_unknown_fields=True):
    """A candidate object: a cylinder (size = radius), block (size = half side) or triangle (size = circumradius)."""

    name: Name
    shape: Literal["cylinder", "block", "triangle"]
    size: Positive
    x: Coord
    y: Coord
    heading: float = 0.0


class CreatureSpec(Struct, frozen=True, forbid_unknown_fields=True):
    """A creature and its sensors: beacons see far, retrievers have a ring and an arm."""

    name: Name
    kind: CreatureKind
    x: Coord
    y: Coord
    heading: float = 0.0
    radius: Positive = 10.0
    speed: Annotated[float, Meta(ge=0, le=100)] = 5.0
    caution_speed: Annotated[float, Meta(ge=0, le=100)] = 1.0
    range_factor: Annotated[float, Meta(ge=1.0, le=20.0)] = 2.0
    arm_length: Annotated[float, Meta(ge=0, le=1000)] = 8.0
    vision_range: Annotated[float, Meta(ge=0, le=100000)] = 0.0
    budget: Budget = Budget()
    chirp_every: Annotated[int, Meta(ge=0, le=100000)] = CHIRP_EVERY  # a wanderer's ticks between chirps; 0: silent
    navigation: Navigation | None = None  # None: the scenario's


class ScheduledCommand(Struct, frozen=True, forbid_unknown_fields=True):
    """An operator command issued by the world at a tick."""

    tick: Annotated[int, Meta(ge=0)]
    cmd: Literal["retrieve", "move", "sleep", "wakeup", "move-object", "add-obstacle", "remove"]
    creature: Name | None = None
    object: Name | None = None
    x: Coord = 0.0
    y: Coord = 0.0
    shape: Literal["cylinder", "block", "triangle"] = "block"
    size: Positive = 10.0


class Timing(Struct, frozen=True, forbid_unknown_fields=True):
    """Wall-clock deadlines of the lockstep (they only matter when something hangs)."""

    # Only a hung creature meets it (a dead one is dropped on its liveliness token at once, a
    # stopped one when its 1 s lease runs out), so it is generous: a loaded machine must not miss ticks.
    tick_deadline_ms: Annotated[float, Meta(gt=0, le=60000)] = 5000.0
    startup_timeout_s: Annotated[float, Meta(gt=0, le=600)] = 30.0


class OperatorLink(Struct, frozen=True, forbid_unknown_fields=True):
    """The operator's link to the co-op: what the paper's "earth-bound human controller" can send, and when.

    Commands to creatures (retrieve, move, sleep, wakeup) reach them `delay` ticks after they are sent,
    and then only at the next tick that is a multiple of `every` (the paper's "only every 40 minutes or
    so"); 0 and 0, the default, is an operator always in touch. The operator's changes to the world
    (moving, adding, removing objects) and fault commands are the experiment's, not the link's.
    """

    every: Annotated[int, Meta(ge=0, le=1_000_000)] = 0
    delay: Annotated[int, Meta(ge=0, le=1_000_000)] = 0

    def due(self, sent: int) -> int:
        """The tick a command sent at tick `sent` reaches its creature."""
        t = sent + self.delay
        return -(-t // self.every) * self.every if self.every > 0 else t


class Scenario(Struct, frozen=True, forbid_unknown_fields=True):
    """Everything a run needs besides its seed."""

    name: str
    radius: Positive
    objects: list[ObjectSpec] = field(default_factory=list)
    creatures: list[CreatureSpec] = field(default_factory=list)
    commands: list[ScheduledCommand] = field(default_factory=list)
    faults: FaultPlan = FaultPlan()
    max_ticks: Annotated[int, Meta(ge=1, le=10_000_000)] = 2000
    timing: Timing = Timing()
    description: str = ""
    # "exclusive": one holder per object, the nearer grasper wins. "paper": any arm in reach latches on,
    # so two retrievers can hold one object and pull it each their way (the paper's tug-of-war).
    grasp: Literal["exclusive", "paper"] = "exclusive"
    operator: OperatorLink = OperatorLink()
    navigation: Navigation = "reactive"  # every creature's, unless its own entry says otherwise

    def creature(self, name: str) -> CreatureSpec:
        for c in self.creatures:
            if c.name == name:
                return c
        raise ScenarioError(f"creatures: no creature named {name!r}")


def _check(sc: Scenario) -> None:
    names: set[str] = set()
    for i, c in enumerate(sc.creatures):
        where = f"creatures[{i}]"
        if c.name in names:
            raise ScenarioError(f"{where}.name: {c.name!r} is used twice")
        names.add(c.name)
        if math.hypot(c.x, c.y) + c.radius > sc.radius:
            raise ScenarioError(f"{where}: {c.name} at ({c.x}, {c.y}) is outside the work area of radius {sc.radius}")
        if c.kind == "beacon" and c.vision_range <= 0:
            raise ScenarioError(f"{where}.vision_range: a beacon needs a vision range > 0, got {c.vision_range}")
    if not sc.creatures:
        raise ScenarioError("creatures: a scenario needs at least one creature")
    objects: set[str] = set()
    for i, o in enumerate(sc.objects):
        where = f"objects[{i}]"
        if o.name in names or o.name in objects:
            raise ScenarioError(f"{where}.name: {o.name!r} is used twice")
        objects.add(o.name)
        if math.hypot(o.x, o.y) + o.size > sc.radius:
            raise ScenarioError(f"{where}: {o.name} at ({o.x}, {o.y}) is outside the work area of radius {sc.radius}")
    for i, cmd in enumerate(sc.commands):
        where = f"commands[{i}]"
        if cmd.cmd in ("retrieve", "move", "sleep", "wakeup") and cmd.creature not in names:
            raise ScenarioError(f"{where}.creature: no creature named {cmd.creature!r}")
        if cmd.cmd in ("retrieve", "move-object", "remove", "add-obstacle") and cmd.object is None:
            raise ScenarioError(f"{where}.object: {cmd.cmd} needs an object name")
        if cmd.cmd == "retrieve" and cmd.object not in objects:
            raise ScenarioError(f"{where}.object: no object named {cmd.object!r}")
    for i, k in enumerate(sc.faults.kills):
        if k.creature not in names:
            raise ScenarioError(f"faults.kills[{i}].creature: no creature named {k.creature!r}")
        if k.restart is not None and k.restart <= k.tick:
            raise ScenarioError(f"faults.kills[{i}].restart: {k.restart} must come after tick {k.tick}")
    for i, p in enumerate(sc.faults.partitions):
        if p.end <= p.start:
            raise ScenarioError(f"faults.partitions[{i}]: end {p.end} must come after start {p.start}")
    for name in sorted(sc.faults.robot.creatures_named() - names):
        raise ScenarioError(f"faults.robot.creatures: no creature named {name!r}")
    lo, hi = sc.faults.latency
    if hi < lo:
        raise ScenarioError(f"faults.latency: {lo}..{hi} is an empty range")
    for kind, link in sc.faults.kinds.items():
        if kind not in RF_KINDS:
            raise ScenarioError(f"faults.kinds: {kind!r} is not an RF message kind ({', '.join(RF_KINDS)})")
        lo, hi = link.latency
        if hi < lo:
            raise ScenarioError(f"faults.kinds.{kind}.latency: {lo}..{hi} is an empty range")


def parse_scenario(data: dict[str, Any]) -> Scenario:
    """Validate a decoded TOML table as a Scenario, naming the bad field on error."""
    try:
        sc = msgspec.convert(data, Scenario)
    except msgspec.ValidationError as exc:
        raise ScenarioError(str(exc)) from None
    _check(sc)
    return sc


def load_scenario(text: str, source: str = "<scenario>") -> Scenario:
    """Parse TOML text into a Scenario."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
    try:
        return parse_scenario(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None
