"""Pictures of the work area in the paper's style, as the live view draws them: one PNG, a folder of PNGs, or a GIF.

Each picture is the scene the page shows at that tick (`coop_actors.view.replay`): bodies and objects,
rings, vision scans, the RF messages around the tick and the open help episodes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from coop_actors.trace.reader import TraceError, TraceReader
from protocol.errors import ScenarioError

__all__ = ["SIZE_IN", "out_kind", "render"]

SIZE_IN = 8.0  # inches: at the default 100 dpi, the work area is 800 x 800 pixels
LEGEND_IN = 0.8  # inches below it for the legend
OutKind = Literal["png", "gif", "dir"]


def out_kind(out: str) -> OutKind:
    """What --out asks for: FILE.png (one picture), FILE.gif (an animation) or a folder of frames."""
    path = Path(out)
    suffix = path.suffix.lower()
    if suffix == ".png":
        return "png"
    if suffix == ".gif":
        return "gif"
    if path.is_dir() or not suffix:
        return "dir"
    raise ScenarioError(f"--out {out!r}: write FILE.png (one picture), FILE.gif (an animation) or DIR (frames)")


def render(
    reader: TraceReader, out: str, ticks: tuple[int, int] | None = None, every: int = 10, dpi: int = 100, fps: int = 10
) -> dict[str, Any]:
    """Draw the scenes of ticks: the last one as FILE.png, every `every`-th into a folder or a .gif."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import PillowWriter

    from coop_actors.trace.draw import draw_legend, draw_scene
    from coop_actors.view.replay import load_replay

    if every < 1:
        raise TraceError("--every must be >= 1")
    kind = out_kind(out)
    rp = load_replay(reader, checks=False)
    chosen = [t for t in rp.ticks if ticks is None or ticks[0] <= t <= ticks[1]]
    if not chosen:
        raise TraceError(f"{reader.path}: no world frames in the ticks asked for")
    if kind == "png":
        chosen = chosen[-1:]
    else:
        chosen = [t for i, t in enumerate(chosen) if i % every == 0 or i == len(chosen) - 1]
    if kind == "dir":
        Path(out).mkdir(parents=True, exist_ok=True)
    else:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(SIZE_IN, SIZE_IN + LEGEND_IN))
    fig.subplots_adjust(left=0.01, right=0.99, bottom=LEGEND_IN / (SIZE_IN + LEGEND_IN), top=0.96)
    draw_legend(fig)  # once: ax.clear() for each frame leaves the figure's legend alone
    writer = PillowWriter(fps=fps) if kind == "gif" else None
    written: list[str] = []
    try:
        if writer is not None:
            writer.setup(fig, out, dpi=dpi)
        for t in chosen:
            draw_scene(ax, rp.scene(t), f"{rp.run or 'run'}  tick {t}")
            if writer is not None:
                writer.grab_frame()
                continue
            path = out if kind == "png" else str(Path(out) / f"frame_{t:06d}.png")
            fig.savefig(path, dpi=dpi)
            written.append(path)
        if writer is not None:
            writer.finish()
    finally:
        plt.close(fig)
    return {"out": out, "frames": len(chosen), "files": [out] if kind == "gif" else written}
