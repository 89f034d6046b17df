"""What the picture's marks mean, and where a label goes so that it covers no other (pure).

The page (`static/draw.js`, sent in the hello) and `coop trace render` (`coop_actors.trace.draw`) draw
their legends from the one `LEGEND` below, so the two can never disagree about a colour.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass

__all__ = [
    "DROPPED",
    "FAMILY",
    "INK",
    "LEGEND",
    "PATH",
    "SCAN",
    "SONAR",
    "TOW_RING",
    "Mark",
    "Rect",
    "label_spots",
    "legend_doc",
    "place_label",
]

INK = "#111111"
FAMILY = {"locate": "#1f5fbf", "help": "#d2691e", "chirp": "#999999", "other": "#666666"}
DROPPED = "#c0392b"
SCAN = "#2e8b57"
TOW_RING = "#8e44ad"
SONAR = "#444444"
PATH = "#2a9d8f"


@dataclass(frozen=True, slots=True)
class Mark:
    """One line of the legend: a swatch drawn as the picture draws that mark, and what it means."""

    label: str
    colour: str
    dash: tuple[int, ...] = ()  # on, off, ... in pixels; empty: solid
    width: float = 1.2
    end: str = ""  # what the swatch adds: body, beacon, square, dot, cross, ring, or nothing


LEGEND: tuple[Mark, ...] = (
    Mark("retriever: heading, arm out", INK, (), 1.2, "body"),
    Mark("beacon", INK, (), 1.2, "beacon"),
    Mark("tow to the object held", INK, (4, 3), 1.0),
    Mark("sonar ring's reading", SONAR, (), 1.4, "square"),
    Mark("ring about the tow", TOW_RING, (), 1.4, "square"),
    Mark("locate RF", FAMILY["locate"], (), 1.8),
    Mark("help RF", FAMILY["help"], (), 1.8),
    Mark("chirp RF", FAMILY["chirp"], (), 1.8),
    Mark("RF in flight", FAMILY["locate"], (2, 4), 1.8, "dot"),
    Mark("RF dropped by the injector", DROPPED, (4, 3), 1.8, "cross"),
    Mark("vision: line of sight", SCAN, (6, 3), 1.2),
    Mark("vision: what blocked it", DROPPED, (6, 3), 1.2),
    Mark("located: where, and who saw it", FAMILY["locate"], (6, 3), 1.2, "ring"),
    Mark("help: stuck (ring), where (+), helper", FAMILY["help"], (8, 4), 1.5, "ring"),
    Mark("trail", "#888888", (1, 3), 0.8),
    Mark("planned path (space map): corners, goal", PATH, (3, 2), 1.3, "dot"),
)


def legend_doc() -> list[dict[str, object]]:
    """LEGEND as the page's hello carries it."""
    return [asdict(m) for m in LEGEND]


Rect = tuple[float, float, float, float]  # x0, y0, x1, y1 in the picture's pixels (y down)
GAP = 3.0  # pixels between a body and its label


def label_spots(px: float, py: float, rp: float, w: float, h: float) -> list[tuple[float, float]]:
    """Where a w x h label of a body at pixel (px, py), rp pixels in radius, may start (left, baseline), best first."""
    right, left = px + rp + GAP, px - rp - GAP - w
    above, below = py - rp - GAP, py + rp + GAP + h
    return [(right, above), (right, below), (left, above), (left, below), (right, above - h - GAP), (left, below + h)]


def _overlaps(a: Rect, b: Rect) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def place_label(spots: Sequence[tuple[float, float]], w: float, h: float, placed: Iterable[Rect]) -> Rect:
    """The first spot at which a w x h label covers no label placed before it (the first spot if none is free)."""
    taken = list(placed)
    rects = [(x, y - h, x + w, y) for x, y in spots]
    return next((r for r in rects if not any(_overlaps(r, t) for t in taken)), rects[0])
