"""Operator interventions on the world (move, add, remove objects) and checks of creature commands."""

from __future__ import annotations

import math

from msgspec import structs

from protocol.errors import CoopError
from protocol.messages import (
    AddObstacle,
    Command,
    Continue,
    MoveObject,
    MoveTo,
    Pause,
    RemoveObject,
    Retrieve,
    Sleep,
    Wakeup,
)
from world_service.geometry import EPS, area_excess, body_footprint, object_footprint, penetration
from world_service.state import (
    Obj,
    WorldState,
    find_body,
    find_obj,
    holders,
    replace_body,
    replace_obj,
    with_object,
    without_object,
)

__all__ = ["InterventionError", "apply_intervention", "check_command_target"]


class InterventionError(CoopError):
    """An operator command the world cannot carry out; the message names the bad value."""


def _fmt(v: float) -> str:
    return f"{v:g}"


def _placed(state: WorldState, o: Obj) -> None:
    where = f"{o.name} at ({_fmt(o.x)}, {_fmt(o.y)})"
    if area_excess(object_footprint(o), state.radius) > EPS:
        raise InterventionError(f"{where} is outside the work area of radius {_fmt(state.radius)}")
    fp = object_footprint(o)
    # Dead bodies count too: the wreck is still there, and a restarted creature must not wake up inside a block.
    for b in state.bodies:
        if penetration(body_footprint(b), fp) > EPS:
            raise InterventionError(f"{where} would overlap {b.name}")
    # Nor onto another object: objects never overlap (the `objects` checker), and the operator may not make them.
    for other in state.objects:
        if other.name != o.name and penetration(object_footprint(other), fp) > EPS:
            raise InterventionError(f"{where} would overlap {other.name}")


def _object(state: WorldState, name: str) -> Obj:
    o = find_obj(state, name)
    if o is None:
        raise InterventionError(f"no object named {name!r}")
    return o


def _released(state: WorldState, o: Obj) -> tuple[WorldState, Obj]:
    for h in holders(o):
        holder = find_body(state, h)
        if holder is not None and holder.holding == o.name:
            state = replace_body(state, structs.replace(holder, holding=None))
    return state, structs.replace(o, held_by=None, co_holders=())


def apply_intervention(state: WorldState, cmd: MoveObject | AddObstacle | RemoveObject) -> WorldState:
    """The world after an operator moves, adds or removes an object; InterventionError if it cannot."""
    if isinstance(cmd, MoveObject):
        state, o = _released(state, _object(state, cmd.name))
        o = structs.replace(o, x=float(cmd.x), y=float(cmd.y))
        _placed(state, o)
        return replace_obj(state, o)
    if isinstance(cmd, AddObstacle):
        if find_obj(state, cmd.name) is not None:
            raise InterventionError(f"name {cmd.name!r} is already used by an object")
        if find_body(state, cmd.name) is not None:
            raise InterventionError(f"name {cmd.name!r} is already used by a creature")
        if cmd.size <= 0:
            raise InterventionError(f"{cmd.name}: size must be > 0, got {cmd.size}")
        o = Obj(
            name=cmd.name,
            shape=cmd.shape,
            size=float(cmd.size),
            x=float(cmd.x),
            y=float(cmd.y),
            heading=float(cmd.heading % 360),
        )
        _placed(state, o)
        return with_object(state, o)
    if isinstance(cmd, RemoveObject):
        _object(state, cmd.name)
        return without_object(state, cmd.name)
    raise InterventionError(f"{type(cmd).__name__} is not an intervention")


def check_command_target(state: WorldState, cmd: Command) -> None:
    """Raise InterventionError if a command names an unknown creature or object, or a point outside the area."""
    if isinstance(cmd, (Retrieve, MoveTo, Sleep, Wakeup)):
        if find_body(state, cmd.creature) is None:
            raise InterventionError(f"no creature named {cmd.creature!r}")
        if isinstance(cmd, Retrieve):
            _object(state, cmd.object)
        elif isinstance(cmd, MoveTo) and math.hypot(cmd.x, cmd.y) > state.radius:
            raise InterventionError(f"({cmd.x}, {cmd.y}) is outside the work area of radius {_fmt(state.radius)}")
        return
    if isinstance(cmd, Pause | Continue):
        return
    if not isinstance(cmd, MoveObject | AddObstacle | RemoveObject):
        raise InterventionError(f"{type(cmd).__name__} is not a creature command or an intervention")
    # An intervention is valid exactly when it can be applied; the result is thrown away.
    apply_intervention(state, cmd)
