"""Shapes of objects and bodies, and the exact penetration tests physics relies on."""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
import shapely
from shapely import Polygon, STRtree
from shapely.geometry import Point

from protocol.radio import circumradius
from world_service.state import Body, Obj, Shape

__all__ = [
    "EPS",
    "SCALAR_BODIES",
    "Footprint",
    "area_excess",
    "body_footprint",
    "cc_radius",
    "cc_radius_of",
    "circle_inside_area",
    "circle_overlaps_object",
    "circles_overlap",
    "distance_to_object",
    "gap_to_object",
    "hypot_np",
    "inner_radius",
    "near_pairs",
    "object_footprint",
    "object_geometry",
    "penetration",
    "point_polygon_signed_distance",
    "translated",
    "vertices",
]

EPS = 1e-9
"""Penetration deeper than this counts; exact contact (depth 0) is allowed."""

Vertices = tuple[tuple[float, float], ...]


class Footprint(NamedTuple):
    """A convex 2D shape: a circle of radius r (no vertices) or a polygon with circumradius r."""

    x: float
    y: float
    r: float
    verts: Vertices = ()


def cc_radius_of(shape: Shape, size: float) -> float:
    """Radius of the circle circumscribing a shape of that size about its centre."""
    return circumradius(shape, size)


def cc_radius(o: Obj) -> float:
    """The paper's cc-radius: radius of the equivalent circumscribing circle."""
    return cc_radius_of(o.shape, o.size)


def inner_radius(o: Obj) -> float:
    """Radius of the largest circle inside the object (used to size sweep steps)."""
    return o.size / 2.0 if o.shape == "triangle" else o.size


@lru_cache(maxsize=4096)
def vertices(shape: Shape, size: float, x: float, y: float, heading: float) -> Vertices:
    """Counter-clockwise corners of a block or triangle; () for a cylinder."""
    if shape == "cylinder":
        return ()
    angles: tuple[float, ...]
    if shape == "block":
        r, angles = size * math.sqrt(2.0), (45.0, 135.0, 225.0, 315.0)
    else:
        r, angles = size, (0.0, 120.0, 240.0)
    out = []
    for a in angles:
        t = math.radians(heading + a)
        out.append((x + r * math.cos(t), y + r * math.sin(t)))
    return tuple(out)


@lru_cache(maxsize=1024)
def _geometry(shape: Shape, size: float, x: float, y: float, heading: float) -> Polygon:
    if shape == "cylinder":
        poly: Polygon = Point(x, y).buffer(size, quad_segs=32)
        return poly
    return Polygon(vertices(shape, size, x, y, heading))


def object_geometry(o: Obj) -> Polygon:
    """A shapely polygon of the object (cylinders approximated, for indexing and drawing only)."""
    return _geometry(o.shape, o.size, o.x, o.y, o.heading)


def object_footprint(o: Obj) -> Footprint:
    """The object's exact convex footprint."""
    return Footprint(o.x, o.y, cc_radius(o), vertices(o.shape, o.size, o.x, o.y, o.heading))


def body_footprint(b: Body) -> Footprint:
    """A body's disc."""
    return Footprint(b.x, b.y, b.radius)


def translated(fp: Footprint, dx: float, dy: float) -> Footprint:
    """The same footprint moved by (dx, dy)."""
    if not fp.verts:
        return Footprint(fp.x + dx, fp.y + dy, fp.r)
    return Footprint(fp.x + dx, fp.y + dy, fp.r, tuple((vx + dx, vy + dy) for vx, vy in fp.verts))


def point_polygon_signed_distance(px: float, py: float, verts: Vertices) -> float:
    """Distance from a point to a convex CCW polygon's boundary, negative inside."""
    n = len(verts)
    inside = True
    deepest = -math.inf
    nearest = math.inf
    for i in range(n):
        ax, ay = verts[i]
        bx, by = verts[(i + 1) % n]
        ex, ey = bx - ax, by - ay
        length = math.hypot(ex, ey)
        # For a CCW polygon the outward normal of edge e is (ey, -ex) / |e|.
        side = ((px - ax) * ey - (py - ay) * ex) / length
        if side > 0.0:
            inside = False
        deepest = max(deepest, side)
        t = ((px - ax) * ex + (py - ay) * ey) / (length * length)
        t = 0.0 if t < 0.0 else 1.0 if t > 1.0 else t
        nearest = min(nearest, math.hypot(px - ax - t * ex, py - ay - t * ey))
    return deepest if inside else nearest


def _sat_overlap(a: Vertices, b: Vertices) -> float:
    # Separating axis theorem for convex polygons: the smallest overlap over all edge normals is the
    # penetration depth, and any axis with overlap <= 0 separates them.
    best = math.inf
    for poly in (a, b):
        n = len(poly)
        for i in range(n):
            ax, ay = poly[i]
            bx, by = poly[(i + 1) % n]
            nx, ny = by - ay, ax - bx
            length = math.hypot(nx, ny)
            nx, ny = nx / length, ny / length
            pa = [vx * nx + vy * ny for vx, vy in a]
            pb = [vx * nx + vy * ny for vx, vy in b]
            overlap = min(max(pa), max(pb)) - max(min(pa), min(pb))
            if overlap < best:
                best = overlap
                if best <= 0.0:
                    return best
    return best


def penetration(a: Footprint, b: Footprint) -> float:
    """How deep two footprints interpenetrate: > 0 overlapping, <= 0 apart or touching."""
    d = math.hypot(a.x - b.x, a.y - b.y)
    reach = a.r + b.r
    if d >= reach or (not a.verts and not b.verts):
        # Exact for two circles; for polygons a bound whose sign is right.
        return reach - d
    if not a.verts:
        return a.r - point_polygon_signed_distance(a.x, a.y, b.verts)
    if not b.verts:
        return b.r - point_polygon_signed_distance(b.x, b.y, a.verts)
    return _sat_overlap(a.verts, b.verts)


def area_excess(fp: Footprint, radius: float) -> float:
    """How far a footprint pokes out of the circular work area (<= 0 inside)."""
    if not fp.verts:
        return math.hypot(fp.x, fp.y) + fp.r - radius
    # A convex polygon lies inside a disc exactly when all its corners do.
    return max(math.hypot(vx, vy) for vx, vy in fp.verts) - radius


def circles_overlap(ax: float, ay: float, ar: float, bx: float, by: float, br: float) -> bool:
    """True if two discs interpenetrate (touching does not count)."""
    return ar + br - math.hypot(ax - bx, ay - by) > EPS


def circle_overlaps_object(x: float, y: float, r: float, o: Obj) -> bool:
    """True if a disc interpenetrates an object (touching does not count)."""
    return penetration(Footprint(x, y, r), object_footprint(o)) > EPS


def circle_inside_area(x: float, y: float, r: float, radius: float) -> bool:
    """True if a disc lies inside the work area of that radius."""
    return math.hypot(x, y) + r <= radius + EPS


def distance_to_object(px: float, py: float, o: Obj) -> float:
    """Distance from a point to an object's geometry (0 if the point is inside it)."""
    if o.shape == "cylinder":
        return max(0.0, math.hypot(px - o.x, py - o.y) - o.size)
    return max(0.0, point_polygon_signed_distance(px, py, vertices(o.shape, o.size, o.x, o.y, o.heading)))


def gap_to_object(x: float, y: float, r: float, o: Obj) -> float:
    """Distance from a disc's perimeter to an object's geometry (negative if they overlap)."""
    if o.shape == "cylinder":
        return math.hypot(x - o.x, y - o.y) - o.size - r
    return point_polygon_signed_distance(x, y, vertices(o.shape, o.size, o.x, o.y, o.heading)) - r


@lru_cache(maxsize=64)
def pair_indices(n: int) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Every unordered pair (i < j) of n items as two index arrays (numpy's triu_indices, cached: it costs ~50 us)."""
    ii, jj = np.triu_indices(n, 1)
    ii.setflags(write=False)
    jj.setflags(write=False)
    return ii, jj


SCALAR_BODIES = 12
"""Up to this many bodies, plain Python beats numpy, whose every call costs more than five bodies' arithmetic."""


def hypot_np(dx: float, dy: float) -> float:
    """numpy's hypot of two floats, to the last bit: the C library's, which math.hypot is not (0.6 % differ)."""
    return abs(complex(dx, dy))


SPATIAL_FROM = 64
"""Below this many bodies, testing every pair in one numpy pass is cheaper than building a spatial index."""


def near_pairs(xy: npt.NDArray[np.float64], bound: float) -> tuple[npt.NDArray[np.intp], npt.NDArray[np.intp]]:
    """Pairs (i < j, in that order) of points that may be within bound of each other: a superset, never fewer.

    Callers apply their exact test to these pairs, so the result is the same as over every pair;
    from SPATIAL_FROM points on, an STRtree finds them, and the cost grows with the neighbours.
    """
    n = len(xy)
    if n < SPATIAL_FROM or not math.isfinite(bound):
        return pair_indices(n)
    points = shapely.points(xy)
    # A hair of slack: the index's float distance must never exclude a pair the exact test would keep.
    a, b = STRtree(points).query(points, predicate="dwithin", distance=bound * (1.0 + 1e-9) + 1e-9)
    keep = a < b
    a, b = a[keep], b[keep]
    order = np.lexsort((b, a))
    return a[order], b[order]
