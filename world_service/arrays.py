"""Arrays of one state's objects and bodies for the vectorised sensors, each built once per tuple."""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np
import numpy.typing as npt
import shapely
from shapely import STRtree

from world_service.geometry import cc_radius, vertices
from world_service.state import Body, Obj

__all__ = [
    "TREE_MIN_OBJECTS",
    "BodyArrays",
    "Floats",
    "IdentityCache",
    "Ints",
    "ObjectArrays",
    "body_arrays",
    "object_arrays",
]

TREE_MIN_OBJECTS = 32
"""Above this many objects an STRtree picks the nearby ones; below it a numpy scan is faster."""

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.intp]


class ObjectArrays:
    """Arrays describing every object of one state, built once per objects tuple."""

    def __init__(self, objects: tuple[Obj, ...]) -> None:
        self.objects = objects
        self.index = {o.name: i for i, o in enumerate(objects)}
        self.xy = np.array([(o.x, o.y) for o in objects], dtype=np.float64).reshape(-1, 2)
        self.cc = np.array([cc_radius(o) for o in objects], dtype=np.float64)
        self.size = np.array([o.size for o in objects], dtype=np.float64)
        self.cylinder = np.array([o.shape == "cylinder" for o in objects], dtype=bool)
        self.max_cc = float(self.cc.max()) if objects else 0.0
        a: list[tuple[float, float]] = []
        b: list[tuple[float, float]] = []
        self.edges: list[range] = []
        for o in objects:
            vs = vertices(o.shape, o.size, o.x, o.y, o.heading)
            self.edges.append(range(len(a), len(a) + len(vs)))
            a.extend(vs)
            b.extend(vs[1:] + vs[:1])
        self.ea = np.array(a, dtype=np.float64).reshape(-1, 2)
        self.eb = np.array(b, dtype=np.float64).reshape(-1, 2)
        self.tree: STRtree | None = None
        if len(objects) > TREE_MIN_OBJECTS:
            # Exact bounding boxes of the circumscribing circles, so a box query never misses an object.
            lo, hi = self.xy - self.cc[:, None], self.xy + self.cc[:, None]
            self.tree = STRtree(shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1]))

    def near(self, x: float, y: float, reach: float) -> Ints:
        """Indices (ascending) of objects whose circumscribing circle comes within `reach` of (x, y)."""
        if self.tree is None:
            d = np.hypot(self.xy[:, 0] - x, self.xy[:, 1] - y) - self.cc
            return np.nonzero(d <= reach)[0]
        idx: Ints = self.tree.query(shapely.box(x - reach, y - reach, x + reach, y + reach))
        d = np.hypot(self.xy[idx, 0] - x, self.xy[idx, 1] - y) - self.cc[idx]
        return np.sort(idx[d <= reach])

    def edges_of(self, idx: Ints) -> Ints:
        """Indices of the polygon edges of those objects."""
        return np.array([e for j in idx.tolist() for e in self.edges[j]], dtype=np.intp)


class BodyArrays:
    """Arrays of alive bodies of one state, built once per bodies tuple."""

    def __init__(self, bodies: tuple[Body, ...]) -> None:
        alive = [b for b in bodies if b.alive]
        self.index = {b.name: i for i, b in enumerate(alive)}
        self.xy = np.array([(b.x, b.y) for b in alive], dtype=np.float64).reshape(-1, 2)
        self.r = np.array([b.radius for b in alive], dtype=np.float64)
        self.reach = np.array([b.range_factor * b.radius for b in alive], dtype=np.float64)


_T = TypeVar("_T")
_K = TypeVar("_K")


class IdentityCache(Generic[_K, _T]):
    """Arrays built once per tuple object: keyed by identity, since hashing a tuple of structs
    each call would cost more than the ray casting it saves."""

    def __init__(self, build: Callable[[_K], _T], size: int = 8) -> None:
        self._build = build
        self._size = size
        self._items: dict[int, tuple[_K, _T]] = {}

    def __call__(self, key: _K) -> _T:
        hit = self._items.get(id(key))
        if hit is not None and hit[0] is key:
            return hit[1]
        value = self._build(key)
        if len(self._items) >= self._size:
            self._items.pop(next(iter(self._items)))
        self._items[id(key)] = (key, value)  # holding key keeps its id from being reused
        return value


object_arrays: IdentityCache[tuple[Obj, ...], ObjectArrays] = IdentityCache(ObjectArrays)
body_arrays: IdentityCache[tuple[Body, ...], BodyArrays] = IdentityCache(BodyArrays)
