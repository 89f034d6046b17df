"""The ring's reading about a tow: the nearest obstruction within the ring's range of the towed object.

The paper's retriever has a :sense "augmented to account for the objects in tow": a tow that catches
on a block's corner must be run away from as the tow, not as the body, or the body's escape from
whatever its own ring sees can push the tow deeper into the corner and jam it there for good.
"""

from __future__ import annotations

import math

from shapely import Polygon
from shapely.geometry import Point
from shapely.ops import nearest_points

from protocol.messages import TowPing
from protocol.wire import to_degrees
from world_service.geometry import cc_radius, object_geometry
from world_service.state import Obj, WorldState, body, find_obj, holders

__all__ = ["tow_proximity"]


def _bearing(ax: float, ay: float, bx: float, by: float) -> int:
    return to_degrees(math.degrees(math.atan2(by - ay, bx - ax)))


def _rim(tow: Obj, shape: Polygon, radius: float) -> tuple[float, float, float]:
    """The gap from the tow to the work area's rim, and the rim point nearest to it."""
    far_x, far_y = max(shape.exterior.coords, key=lambda p: math.hypot(p[0], p[1]))
    norm = math.hypot(far_x, far_y) or 1.0
    return radius - norm, far_x / norm * radius, far_y / norm * radius


def tow_proximity(state: WorldState, name: str) -> TowPing | None:
    """What the ring makes of the tow's surroundings, or None if nothing is within range of it."""
    me = body(state, name)
    tow = find_obj(state, me.holding) if me.holding is not None else None
    margin = (me.range_factor - 1.0) * me.radius
    if tow is None or name not in holders(tow) or margin <= 0.0:
        return None
    shape = object_geometry(tow)
    reach = cc_radius(tow) + margin
    found: list[tuple[float, float, float]] = []  # (gap, x, y) of each obstruction's nearest point
    for o in state.objects:
        if o.name == tow.name or math.hypot(o.x - tow.x, o.y - tow.y) - cc_radius(o) > reach:
            continue
        other = object_geometry(o)
        gap = shape.distance(other)
        if gap <= margin:
            p = nearest_points(shape, other)[1]
            found.append((gap, p.x, p.y))
    for b in state.bodies:
        if b.name == name or not b.alive or math.hypot(b.x - tow.x, b.y - tow.y) - b.radius > reach:
            continue
        gap = max(0.0, shape.distance(Point(b.x, b.y)) - b.radius)
        if gap <= margin:
            p = nearest_points(shape, Point(b.x, b.y))[0]
            d = math.hypot(p.x - b.x, p.y - b.y) or 1.0
            found.append((gap, b.x + (p.x - b.x) / d * b.radius, b.y + (p.y - b.y) / d * b.radius))
    gap, rx, ry = _rim(tow, shape, state.radius)
    if gap <= margin:
        found.append((max(0.0, gap), rx, ry))
    if not found:
        return None
    gap, x, y = min(found)
    return TowPing(
        angle=_bearing(me.x, me.y, x, y),
        distance=min(65535, round(math.hypot(x - me.x, y - me.y))),
        away=_bearing(x, y, tow.x, tow.y),
        gap=min(65535, round(gap)),
    )
