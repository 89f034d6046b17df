"""World states for the world service's tests: a body with plain defaults, and a state holding bodies and objects."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

from world_service.state import Body, Obj, WorldState

__all__ = ["mk_body", "world"]


def mk_body(name: str, x: float, y: float, **kw: Any) -> Body:
    """A retriever of radius 10 at (x, y), heading 0, standing still; kw overrides any field."""
    fields: dict[str, Any] = {"kind": "retriever", "radius": 10.0, "heading": 0.0, "speed": 0.0, "range_factor": 2.0}
    fields |= {"arm_length": 8.0, "vision_range": 0.0} | kw
    return Body(name=name, x=x, y=y, **fields)


def world(bodies: Iterable[Body], objects: Iterable[Obj] = (), radius: float = 400.0, tick: int = 0) -> WorldState:
    """A state of these bodies and objects, each sorted by name as the world keeps them."""
    return WorldState(
        tick=tick,
        radius=radius,
        bodies=tuple(sorted(bodies, key=lambda b: b.name)),
        objects=tuple(sorted(objects, key=lambda o: o.name)),
    )
