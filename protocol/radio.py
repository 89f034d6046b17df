"""The RF medium's range: how likely a message is lost between two creatures at a distance (pure).

A transceiver delivers for certain within `certain`, never beyond `range`, and in between loses a
message with a probability that rises with distance: linearly, or as the log of the distance (the
shape of a log-distance path loss seen against a fixed receiver threshold). Each object whose
circumscribing circle the line of sight crosses loses a further `wall_loss`. A range of 0 turns the
model off: every creature hears every other, as before there was a range.

The world computes every receiver's link losses from the poses of its frame (whole units, as the
trace records them) and hands them to that receiver's injector only, never to its brain; the audit
recomputes them from the same frame, so both get the same floats.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Annotated, Literal

from msgspec import Meta, Struct

from protocol.poses import BodyPose, Link, ObjectPose

__all__ = [
    "LINK_TICKS",
    "Link",
    "Radio",
    "circumradius",
    "edge_loss",
    "frame_links",
    "link_losses",
    "segment_crosses",
]

LINK_TICKS = 64
"""Ticks of links a receiver's injector and the world's RF ledger keep: a message is heard, and an act
reports it, within a tick or two of its send tick while the lockstep waits for it; this much covers a
creature that was slow for a while."""

Distance = Annotated[float, Meta(ge=0.0, le=100_000.0)]
Fraction = Annotated[float, Meta(ge=0.0, le=1.0)]


class Radio(Struct, frozen=True, forbid_unknown_fields=True):
    """The medium's range model (`range` 0: no range, every creature hears every other)."""

    range: Distance = 0.0
    certain: Distance = 0.0
    model: Literal["linear", "log"] = "linear"
    wall_loss: Fraction = 0.0

    @property
    def on(self) -> bool:
        return self.range > 0.0


def edge_loss(radio: Radio, d: float) -> float:
    """The medium's loss at distance d, before any wall: 0 within `certain`, 1 at `range` and beyond."""
    if not radio.on:
        return 0.0  # no range: every creature hears every other
    if d >= radio.range:
        return 1.0
    if d <= radio.certain:
        return 0.0
    if radio.model == "linear":
        return (d - radio.certain) / (radio.range - radio.certain)
    near = max(radio.certain, 1.0)
    return min(1.0, max(0.0, math.log(d / near) / math.log(radio.range / near)))


def segment_crosses(ax: float, ay: float, bx: float, by: float, cx: float, cy: float, r: float) -> bool:
    """Whether the segment a-b passes within r of the point c."""
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((cx - ax) * dx + (cy - ay) * dy) / length2))
    return math.hypot(ax + t * dx - cx, ay + t * dy - cy) < r


def link_losses(
    radio: Radio,
    bodies: Sequence[tuple[str, int, int]],
    walls: Sequence[tuple[int, int, float]] = (),
    receivers: Sequence[str] | None = None,
) -> dict[str, list[Link]]:
    """For each receiver, every other body it can hear (loss below 1), in name order.

    bodies are (name, x, y) of the alive creatures; walls are (x, y, circumscribing radius) of the
    objects, used only when the radio has a wall loss.
    """
    wanted = set(receivers) if receivers is not None else None
    # Buckets a range wide: a body hears only bodies of its own and the 8 buckets around it, so the cost
    # grows with the neighbours, not with every pair.
    size = radio.range if radio.on else math.inf
    cells: dict[tuple[int, int], list[tuple[str, int, int]]] = {}
    for b in bodies:
        cells.setdefault((math.floor(b[1] / size), math.floor(b[2] / size)), []).append(b)
    out: dict[str, list[Link]] = {}
    for name, x, y in sorted(bodies):
        if wanted is not None and name not in wanted:
            continue
        cx, cy = math.floor(x / size), math.floor(y / size)
        near = sorted(b for i in (-1, 0, 1) for j in (-1, 0, 1) for b in cells.get((cx + i, cy + j), ()))
        links: list[Link] = []
        for other, ox, oy in near:
            if other == name:
                continue
            loss = edge_loss(radio, math.hypot(ox - x, oy - y))
            if loss >= 1.0:
                continue
            if radio.wall_loss > 0.0:
                # The segment is always drawn from the first name to the second, so the two ends of a
                # link compute the same float and every link is symmetric.
                (ax, ay), (bx, by) = ((x, y), (ox, oy)) if name < other else ((ox, oy), (x, y))
                crossed = sum(1 for wx, wy, wr in walls if segment_crosses(ax, ay, bx, by, wx, wy, wr))
                if crossed:
                    loss = 1.0 - (1.0 - loss) * (1.0 - radio.wall_loss) ** crossed
            if loss < 1.0:
                links.append(Link(other, loss))
        out[name] = links
    return out


def circumradius(shape: str, size: float) -> float:
    """Radius of the circle circumscribing a shape of that size (a block's size is its half side)."""
    return size * math.sqrt(2.0) if shape == "block" else size


def frame_links(
    radio: Radio,
    bodies: Sequence[BodyPose],
    objects: Sequence[ObjectPose] = (),
    receivers: Sequence[str] | None = None,
) -> dict[str, list[Link]]:
    """link_losses from the poses of a world frame (the world's and the audit's one way to compute them)."""
    alive = [(b.name, b.x, b.y) for b in bodies if b.alive]
    walls = [(o.x, o.y, circumradius(o.shape, float(o.size))) for o in objects] if radio.wall_loss > 0.0 else []
    return link_losses(radio, alive, walls, receivers)
