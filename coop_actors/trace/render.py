"""Pictures of the work area in the paper's style, from a trace's world frames: PNG frames or an animated GIF."""

from __future__ import annotations

import math
from collections import deque
from pathlib import Path
from typing import Any

from coop_actors.trace.foxglove import outline
from coop_actors.trace.load import frames, run_meta
from coop_actors.trace.reader import TraceError, TraceReader
from protocol.messages import WorldFrame

__all__ = ["render"]

TRAIL = 40  # ticks of trail behind each creature
INK = "black"


def _arm_lengths(reader: TraceReader) -> dict[str, float]:
    return {str(c.get("name")): float(c.get("arm_length", 0) or 0) for c in run_meta(reader).creatures}


def _draw(
    ax: Any, f: WorldFrame, trails: dict[str, deque[tuple[int, int]]], arms: dict[str, float], title: str
) -> None:
    from matplotlib.patches import Circle, Polygon

    ax.clear()
    ax.set_aspect("equal")
    ax.axis("off")
    r = f.radius
    ax.set_xlim(-1.08 * r, 1.08 * r)
    ax.set_ylim(-1.08 * r, 1.08 * r)
    ax.add_patch(Circle((0, 0), r, fill=False, lw=1.2, ec=INK))
    where = {o.name: (o.x, o.y) for o in f.objects}
    for o in f.objects:
        if o.shape == "cylinder":
            ax.add_patch(Circle((o.x, o.y), o.size, fill=False, lw=1.0, ec=INK))
        else:
            ax.add_patch(
                Polygon(outline(o.shape, o.size, o.x, o.y, o.heading)[:-1], closed=True, fill=False, lw=1.0, ec=INK)
            )
        ax.text(o.x, o.y - o.size - 6, o.name, ha="center", va="top", fontsize=6, family="serif")
    for b in f.bodies:
        trail = trails.get(b.name)
        if trail and len(trail) > 1:
            xs, ys = zip(*trail, strict=True)
            ax.plot(xs, ys, ls=":", lw=0.7, color="0.45")
        face = INK if b.alive else "white"
        ax.add_patch(Circle((b.x, b.y), b.radius, fc=face, ec=INK, lw=0.8))
        h = math.radians(b.heading)
        ax.plot([b.x, b.x + 1.7 * b.radius * math.cos(h)], [b.y, b.y + 1.7 * b.radius * math.sin(h)], color=INK, lw=1.0)
        if b.arm_extended:
            a = math.radians(b.arm_direction)
            reach = b.radius + (arms.get(b.name) or 2.0 * b.radius)
            ax.plot(
                [b.x + b.radius * math.cos(a), b.x + reach * math.cos(a)],
                [b.y + b.radius * math.sin(a), b.y + reach * math.sin(a)],
                color=INK,
                lw=2.0,
            )
        if b.holding and b.holding in where:
            ox, oy = where[b.holding]
            ax.plot([b.x, ox], [b.y, oy], ls="--", lw=0.9, color=INK)
        ax.text(b.x + b.radius + 3, b.y + b.radius + 3, b.name, fontsize=7, family="serif")
    ax.set_title(title, fontsize=8, family="serif")


def render(
    reader: TraceReader, out: str, ticks: tuple[int, int] | None = None, every: int = 10, dpi: int = 80, fps: int = 10
) -> dict[str, Any]:
    """Draw every `every`-th frame within ticks into out: a folder of PNGs, or one .gif."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    if every < 1:
        raise TraceError("--every must be >= 1")
    arms = _arm_lengths(reader)
    gif = out.lower().endswith(".gif")
    folder = None if gif else Path(out)
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(5, 5))
    writer = PillowWriter(fps=fps) if gif else None
    trails: dict[str, deque[tuple[int, int]]] = {}
    written: list[str] = []
    drawn = 0
    try:
        if writer is not None:
            writer.setup(fig, out, dpi=dpi)
        ordered = sorted((f for _t, f in frames(reader, ticks)), key=lambda f: f.tick)
        for i, f in enumerate(ordered):
            for b in f.bodies:
                trails.setdefault(b.name, deque(maxlen=TRAIL)).append((b.x, b.y))
            if i % every and i != len(ordered) - 1:
                continue
            _draw(ax, f, trails, arms, f"tick {f.tick}")
            drawn += 1
            if writer is not None:
                writer.grab_frame()
            elif folder is not None:
                path = folder / f"frame_{f.tick:06d}.png"
                fig.savefig(path, dpi=dpi)
                written.append(str(path))
    finally:
        if writer is not None and drawn:
            writer.finish()
        plt.close(fig)
    if not drawn:
        raise TraceError(f"{reader.path}: no world frames in the ticks asked for")
    return {"out": out, "frames": drawn, "files": [out] if gif else written}
