"""One scene of the live view drawn with matplotlib, as the page draws it (coop_actors/view/static/draw.js)."""

from __future__ import annotations

import math
from typing import Any

from coop_actors.view.legend import (
    DROPPED,
    FAMILY,
    INK,
    LEGEND,
    PATH,
    SCAN,
    SONAR,
    TOW_RING,
    Rect,
    label_spots,
    place_label,
)

__all__ = ["draw_legend", "draw_scene"]

FADE = 12  # as the page: ticks a message line or scan stays visible
SERIF = "serif"


def _toward(x: float, y: float, deg: float, dist: float) -> tuple[float, float]:
    a = math.radians(deg)
    return x + dist * math.cos(a), y + dist * math.sin(a)


def _fade(age: int, span: int = FADE) -> float:
    return 1.0 if age < 0 else max(0.0, 1.0 - age / span)


def _pixels(ax: Any, x: float, y: float) -> tuple[float, float]:
    """Where (x, y) is in the figure's pixels, y down as on the page's canvas."""
    px, py = ax.transData.transform((x, y))
    return float(px), float(ax.figure.bbox.height - py)


def _text_size(ax: Any, text: str, points: float) -> tuple[float, float]:
    scale = ax.figure.dpi / 72.0
    return 0.55 * points * len(text) * scale, points * scale  # the serif's mean width: no renderer needed


def _objects(ax: Any, scene: dict[str, Any], placed: list[Rect]) -> None:
    from matplotlib.patches import Circle, Polygon

    for o in scene["objects"]:
        face = "#dddddd" if o["held_by"] else "white"
        if o["shape"] == "cylinder":
            patch: Any = Circle((o["x"], o["y"]), o["size"], fc=face, ec=INK, lw=1.0, zorder=2)
        else:
            patch = Polygon(o["outline"][:-1], closed=True, fc=face, ec=INK, lw=1.0, zorder=2)
        ax.add_patch(patch)
        ax.text(o["x"], o["y"] - o["size"] - 4, o["name"], ha="center", va="top", fontsize=7, family=SERIF, zorder=6)
        px, py = _pixels(ax, o["x"], o["y"] - o["size"] - 4)
        w, h = _text_size(ax, o["name"], 7)
        placed.append((px - w / 2, py, px + w / 2, py + h))
        x0, y0 = _pixels(ax, o["x"] - o["size"], o["y"] + o["size"])  # no label covers an object either
        x1, y1 = _pixels(ax, o["x"] + o["size"], o["y"] - o["size"])
        placed.append((x0, y0, x1, y1))


def _rings(ax: Any, scene: dict[str, Any]) -> None:
    from matplotlib.patches import Circle

    for b in scene["bodies"]:
        if b["ring"]:
            ax.add_patch(Circle((b["x"], b["y"]), b["ring_range"], fill=False, ec="#bbbbbb", lw=0.5, ls=":", zorder=1))
        for ping, colour in ((b["ring"], SONAR), (b["tow"], TOW_RING)):
            if ping:
                hx, hy = _toward(b["x"], b["y"], ping["angle"], ping["distance"])
                ax.plot([b["x"], hx], [b["y"], hy], color=colour, lw=1.1, zorder=4)
                ax.plot([hx], [hy], marker="s", ms=2.5, color=colour, zorder=4)


def _messages(ax: Any, scene: dict[str, Any], where: dict[str, Any]) -> None:
    for m in scene["messages"]:
        a, b = where.get(m["from"]), where.get(m["to"])
        if a is None or b is None:
            continue
        alpha = _fade(m["age"]) * (0.3 if m["overheard"] else 0.95)
        lw = 0.6 if m["overheard"] else 1.4
        colour = DROPPED if m["dropped"] else FAMILY.get(m["family"], FAMILY["other"])
        if m["dropped"]:
            mx, my = (a["x"] + b["x"]) / 2, (a["y"] + b["y"]) / 2
            ax.plot([a["x"], mx], [a["y"], my], color=colour, lw=lw, ls="--", alpha=alpha, zorder=3)
            ax.plot([mx], [my], marker="x", ms=5, color=colour, alpha=alpha, zorder=3)
        elif m["age"] < 0:
            first = min(m["due"])
            f = min(1.0, max(0.0, (scene["tick"] - m["sent"]) / max(1, first - m["sent"])))
            ax.plot([a["x"], b["x"]], [a["y"], b["y"]], color=colour, lw=lw, ls=":", alpha=alpha, zorder=3)
            px, py = a["x"] + (b["x"] - a["x"]) * f, a["y"] + (b["y"] - a["y"]) * f
            ax.plot([px], [py], marker="o", ms=3.5, color=colour, alpha=alpha, zorder=3)
        else:
            ax.plot([a["x"], b["x"]], [a["y"], b["y"]], color=colour, lw=lw, alpha=alpha, zorder=3)


def _scans(ax: Any, scene: dict[str, Any], where: dict[str, Any], objects: dict[str, Any]) -> None:
    from matplotlib.patches import Circle

    for s in scene["scans"]:
        me = where.get(s["creature"])
        if me is None:
            continue
        alpha = max(0.15, _fade(s["age"]))
        if s["found"]:
            ax.plot([me["x"], s["x"]], [me["y"], s["y"]], color=SCAN, lw=1.0, ls="--", alpha=alpha, zorder=3)
        for name in s["obstructed_by"]:
            o = objects.get(name)
            if o is not None:
                ax.plot([me["x"], o["x"]], [me["y"], o["y"]], color=DROPPED, lw=1.0, ls="--", alpha=alpha, zorder=3)
    for loc in scene["located"]:
        if loc["x"] is not None and loc["y"] is not None:
            alpha = max(0.15, _fade(loc["age"], 3 * FADE))
            ring = Circle((loc["x"], loc["y"]), 8, fill=False, ec=FAMILY["locate"], lw=1.0, alpha=alpha, zorder=4)
            ax.add_patch(ring)
            by = where.get(loc["by"] or "")
            if by is not None:  # the beacon that saw it: its line of sight, as the locate answer says
                xs, ys = [by["x"], loc["x"]], [by["y"], loc["y"]]
                ax.plot(xs, ys, color=FAMILY["locate"], lw=0.9, ls="--", alpha=alpha, zorder=3)


def _help(ax: Any, scene: dict[str, Any], where: dict[str, Any]) -> None:
    from matplotlib.patches import Circle

    colour = FAMILY["help"]
    for e in scene["help"]:
        r = where.get(e["requester"])
        if r is None:
            continue
        ax.add_patch(Circle((r["x"], r["y"]), r["radius"] + 6, fill=False, ec=colour, lw=2.2, zorder=5))
        if e["x"] is not None and e["y"] is not None:
            ax.plot([e["x"]], [e["y"]], marker="+", ms=8, mew=1.5, color=colour, zorder=5)
        h = where.get(e["helper"] or "")
        if h is not None:
            ax.plot([h["x"], r["x"]], [h["y"], r["y"]], color=colour, lw=1.2, ls=(0, (6, 3)), zorder=5)
            ax.add_patch(Circle((h["x"], h["y"]), h["radius"] + 4, fill=False, ec=colour, lw=1.2, zorder=5))


def _paths(ax: Any, scene: dict[str, Any], where: dict[str, Any]) -> None:
    """Each map-guided creature's last planned path, from where it stands through the corners it planned to its goal."""
    for p in scene.get("paths", []):
        b = where.get(p["creature"])
        if b is None or not p["points"]:
            continue
        xs, ys = zip(*[(b["x"], b["y"]), *p["points"]], strict=True)
        ax.plot(xs, ys, color=PATH, lw=1.3, ls=(0, (3, 2)), zorder=4)
        ax.plot(xs[1:], ys[1:], ls="", marker="o", ms=2.5, color=PATH, zorder=4)


def _bodies(ax: Any, scene: dict[str, Any], objects: dict[str, Any], placed: list[Rect]) -> None:
    from matplotlib.patches import Circle

    for b in scene["bodies"]:  # no label covers a creature
        px, py = _pixels(ax, b["x"], b["y"])
        rp = _pixels(ax, b["x"] + b["radius"], b["y"])[0] - px
        placed.append((px - rp, py - rp, px + rp, py + rp))
    for b in scene["bodies"]:
        x, y, r = b["x"], b["y"], b["radius"]
        held = objects.get(b["holding"] or "")
        if held is not None:
            ax.plot([x, held["x"]], [y, held["y"]], ls="--", lw=0.9, color=INK, zorder=6)
        ax.add_patch(Circle((x, y), r, fc=INK if b["alive"] else "white", ec=INK, lw=0.8, zorder=7))
        if b["kind"] == "beacon":
            d = 0.6 * r
            ax.plot([x - d, x + d], [y, y], color="white", lw=0.8, zorder=8)
            ax.plot([x, x], [y - d, y + d], color="white", lw=0.8, zorder=8)
        hx, hy = _toward(x, y, b["heading"], 1.7 * r)
        ax.plot([x, hx], [y, hy], color=INK, lw=1.0, zorder=8)
        if b["arm"]:
            ax_, ay = _toward(x, y, b["arm_dir"], r)
            ex, ey = _toward(x, y, b["arm_dir"], b["reach"])
            ax.plot([ax_, ex], [ay, ey], color=INK, lw=2.0, zorder=8)
        tag = b["name"] + (" z" if b["asleep"] else "") + ("" if b["alive"] else " (gone)")
        _label(ax, x, y, r, tag, placed)


LABEL_PT = 8.0  # a body label's font size, in points


def _label(ax: Any, x: float, y: float, r: float, tag: str, placed: list[Rect]) -> None:
    """A body's label at the first spot beside it that covers no label drawn before (as the page places them)."""
    px, py = _pixels(ax, x, y)
    rp = _pixels(ax, x + r, y)[0] - px
    w, h = _text_size(ax, tag, LABEL_PT)
    rect = place_label(label_spots(px, py, rp, w, h), w, h, placed)
    placed.append(rect)
    lx, ly = ax.transData.inverted().transform((rect[0], ax.figure.bbox.height - rect[3]))
    ax.text(lx, ly, tag, fontsize=LABEL_PT, family=SERIF, zorder=9, va="baseline")


def draw_legend(fig: Any) -> None:
    """What every mark means, in a band below the work area (the page's legend, from the same LEGEND)."""
    from matplotlib.lines import Line2D

    ends = {"body": "o", "beacon": "P", "square": "s", "dot": "o", "cross": "x", "ring": "o"}
    handles = [
        Line2D(
            [0],
            [0],
            color=m.colour,
            lw=m.width,
            ls=(0, m.dash) if m.dash else "-",
            marker=ends.get(m.end, ""),
            mfc="none" if m.end == "ring" else m.colour,
            ms=6 if m.end in ("body", "beacon", "ring") else 4,
            label=m.label,
        )
        for m in LEGEND
    ]
    fig.legend(
        handles=handles, loc="lower center", ncol=4, fontsize=7, frameon=False, prop={"family": SERIF, "size": 7}
    )


def draw_scene(ax: Any, scene: dict[str, Any], title: str) -> None:
    """Draw a scene document (coop_actors.view.scene.build_scene) on a cleared matplotlib axis."""
    from matplotlib.patches import Circle

    ax.clear()
    ax.set_aspect("equal")
    ax.axis("off")
    radius = scene["radius"]
    ax.set_xlim(-1.08 * radius, 1.08 * radius)
    ax.set_ylim(-1.08 * radius, 1.08 * radius)
    ax.add_patch(Circle((0, 0), radius, fill=False, lw=1.2, ec=INK))
    where = {b["name"]: b for b in scene["bodies"]}
    objects = {o["name"]: o for o in scene["objects"]}
    for pts in scene["trails"].values():
        if len(pts) > 1:
            xs, ys = zip(*pts, strict=True)
            ax.plot(xs, ys, ls=":", lw=0.7, color="0.5", zorder=1)
    placed: list[Rect] = []  # labels (and bodies) drawn so far, in pixels: a label goes where it covers none
    _objects(ax, scene, placed)
    _rings(ax, scene)
    _scans(ax, scene, where, objects)
    _messages(ax, scene, where)
    _help(ax, scene, where)
    _paths(ax, scene, where)
    _bodies(ax, scene, objects, placed)
    ax.set_title(title, fontsize=10, family=SERIF)
