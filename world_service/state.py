"""The world's state: immutable bodies, objects and encounters, and small pure helpers."""

from __future__ import annotations

import bisect
from collections.abc import Iterable
from typing import Literal

from msgspec import Struct, structs

from protocol.scenario import Scenario

__all__ = [
    "Body",
    "BodyKind",
    "Obj",
    "Shape",
    "WorldState",
    "body",
    "find_body",
    "find_obj",
    "holders",
    "initial_state",
    "let_go",
    "obj",
    "replace_bodies",
    "replace_body",
    "replace_obj",
    "replace_objects",
    "set_alive",
    "with_object",
    "without_object",
]

BodyKind = Literal["retriever", "beacon", "wanderer"]
Shape = Literal["cylinder", "block", "triangle"]
GraspRule = Literal["exclusive", "paper"]


class Body(Struct, frozen=True):
    """One creature's platform: a disc with an optional arm and sensors."""

    name: str
    kind: BodyKind
    radius: float
    x: float
    y: float
    heading: float
    speed: float
    range_factor: float
    arm_length: float
    vision_range: float
    arm_extended: bool = False
    arm_direction: float = 0.0
    holding: str | None = None
    moved: bool = False
    alive: bool = True


class Obj(Struct, frozen=True):
    """One object in the work area: a cylinder, block or equilateral triangle."""

    name: str
    shape: Shape
    size: float
    x: float
    y: float
    heading: float = 0.0
    held_by: str | None = None
    co_holders: tuple[str, ...] = ()  # further holders, under the paper's grasp rule only


class WorldState(Struct, frozen=True):
    """The whole world after `tick` steps; bodies and objects are sorted by name."""

    tick: int
    radius: float
    bodies: tuple[Body, ...]
    objects: tuple[Obj, ...]
    encounters: tuple[tuple[str, str], ...] = ()
    grasp: GraspRule = "exclusive"


def holders(o: Obj) -> tuple[str, ...]:
    """Every creature holding the object, the first grasper first."""
    return o.co_holders if o.held_by is None else (o.held_by, *o.co_holders)


def let_go(o: Obj, name: str) -> Obj:
    """The object once `name` no longer holds it; the next holder, if any, becomes the first."""
    rest = tuple(h for h in holders(o) if h != name)
    return structs.replace(o, held_by=rest[0] if rest else None, co_holders=rest[1:])


def _by_name(b: Body | Obj) -> str:
    return b.name


def initial_state(scenario: Scenario) -> WorldState:
    """Build tick 0 of a scenario: bodies at rest, arms retracted, nothing held."""
    bodies = tuple(
        sorted(
            (
                Body(
                    name=c.name,
                    kind=c.kind,
                    radius=float(c.radius),
                    x=float(c.x),
                    y=float(c.y),
                    heading=float(c.heading) % 360.0,
                    speed=0.0,
                    range_factor=float(c.range_factor),
                    arm_length=float(c.arm_length),
                    vision_range=float(c.vision_range),
                )
                for c in scenario.creatures
            ),
            key=_by_name,
        )
    )
    objects = tuple(
        sorted(
            (
                Obj(
                    name=o.name,
                    shape=o.shape,
                    size=float(o.size),
                    x=float(o.x),
                    y=float(o.y),
                    heading=float(o.heading) % 360.0,
                )
                for o in scenario.objects
            ),
            key=_by_name,
        )
    )
    # Encounters start empty so that creatures placed within range of each other are reported at tick 1.
    return WorldState(tick=0, radius=float(scenario.radius), bodies=bodies, objects=objects, grasp=scenario.grasp)


def _index(items: tuple[Body, ...] | tuple[Obj, ...], name: str) -> int:
    # Both tuples are kept sorted by name, so a binary search finds an entry in O(log n).
    i = bisect.bisect_left(items, name, key=_by_name)
    if i < len(items) and items[i].name == name:
        return i
    return -1


def find_body(state: WorldState, name: str) -> Body | None:
    """The body named `name`, or None."""
    i = _index(state.bodies, name)
    return state.bodies[i] if i >= 0 else None


def find_obj(state: WorldState, name: str) -> Obj | None:
    """The object named `name`, or None."""
    i = _index(state.objects, name)
    return state.objects[i] if i >= 0 else None


def body(state: WorldState, name: str) -> Body:
    """The body named `name`; KeyError if there is none."""
    b = find_body(state, name)
    if b is None:
        raise KeyError(name)
    return b


def obj(state: WorldState, name: str) -> Obj:
    """The object named `name`; KeyError if there is none."""
    o = find_obj(state, name)
    if o is None:
        raise KeyError(name)
    return o


def replace_body(state: WorldState, new: Body) -> WorldState:
    """The state with the body of the same name replaced by `new`."""
    i = _index(state.bodies, new.name)
    if i < 0:
        raise KeyError(new.name)
    return structs.replace(state, bodies=(*state.bodies[:i], new, *state.bodies[i + 1 :]))


def replace_obj(state: WorldState, new: Obj) -> WorldState:
    """The state with the object of the same name replaced by `new`."""
    i = _index(state.objects, new.name)
    if i < 0:
        raise KeyError(new.name)
    return structs.replace(state, objects=(*state.objects[:i], new, *state.objects[i + 1 :]))


def replace_bodies(state: WorldState, new: Iterable[Body]) -> WorldState:
    """The state with several bodies replaced at once (matched by name)."""
    by_name = {b.name: b for b in new}
    return structs.replace(state, bodies=tuple(by_name.get(b.name, b) for b in state.bodies))


def replace_objects(state: WorldState, new: Iterable[Obj]) -> WorldState:
    """The state with several objects replaced at once (matched by name)."""
    by_name = {o.name: o for o in new}
    return structs.replace(state, objects=tuple(by_name.get(o.name, o) for o in state.objects))


def with_object(state: WorldState, new: Obj) -> WorldState:
    """The state with a new object inserted in name order."""
    if find_obj(state, new.name) is not None:
        raise KeyError(new.name)
    return structs.replace(state, objects=tuple(sorted((*state.objects, new), key=_by_name)))


def without_object(state: WorldState, name: str) -> WorldState:
    """The state without object `name`; its holder, if any, lets go."""
    o = obj(state, name)
    for h in holders(o):
        holder = find_body(state, h)
        if holder is not None and holder.holding == name:
            state = replace_body(state, structs.replace(holder, holding=None))
    return structs.replace(state, objects=tuple(x for x in state.objects if x.name != name))


def set_alive(state: WorldState, name: str, alive: bool) -> WorldState:
    """Kill or revive a body; a dying body stops and drops what it holds where it is."""
    b = body(state, name)
    if b.alive == alive:
        return state
    if alive:
        return replace_body(state, structs.replace(b, alive=True))
    if b.holding is not None:
        o = find_obj(state, b.holding)
        if o is not None and name in holders(o):
            state = replace_obj(state, let_go(o, name))
    state = replace_body(state, structs.replace(b, alive=False, holding=None, speed=0.0, moved=False))
    # A dead body can no longer be met, so its current encounters end with it.
    return structs.replace(state, encounters=tuple(p for p in state.encounters if name not in p))
