"""PNG plots of a campaign (matplotlib, Agg): success vs loss, ticks to finish, and where failures fall."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from coop_actors.campaign.beacons import VISION_RANGE, PlacementSummary
from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.settings import Setting
from coop_actors.campaign.stats import SettingSummary, wilson

__all__ = ["plot_beacons", "plot_campaign"]


def _plt() -> Any:
    import matplotlib

    matplotlib.use("Agg")  # files only: campaigns run headless
    import matplotlib.pyplot as plt

    return plt


def _series_label(settings: Setting) -> str:
    lo, hi = settings.latency
    parts = [f"latency {lo}" if lo == hi else f"latency {lo}..{hi}"]
    if settings.dup:
        parts.append(f"dup {settings.dup:g}")
    return ", ".join(parts)


def success_vs_loss(summaries: list[SettingSummary], path: Path, title: str) -> None:
    """Success rate against loss, one line per latency (and dup), with Wilson 95 % bars."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    lines: dict[str, list[SettingSummary]] = {}
    for s in summaries:
        lines.setdefault(_series_label(s.settings), []).append(s)
    for label, group in lines.items():
        group = sorted(group, key=lambda s: s.settings.loss)
        xs = [s.settings.loss for s in group]
        ys = [s.success_rate for s in group]
        cis = [wilson(s.successes, s.runs) for s in group]
        err = [
            [max(0.0, y - lo) for y, (lo, _) in zip(ys, cis, strict=True)],
            [max(0.0, hi - y) for y, (_, hi) in zip(ys, cis, strict=True)],
        ]
        ax.errorbar(xs, ys, yerr=err, marker="o", capsize=3, label=label)
    ax.set_xlabel("RF loss probability")
    ax.set_ylabel("runs succeeded (Wilson 95 % CI)")
    ax.set_ylim(-0.02, 1.02)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def ticks_distribution(summaries: list[SettingSummary], path: Path, title: str) -> None:
    """Ticks to finish of the successful runs, one box per setting."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(max(6.0, 0.9 * len(summaries) + 2), 4.5))
    data = [s.ticks_ok for s in summaries]
    positions = list(range(1, len(summaries) + 1))
    shown = [(p, d) for p, d in zip(positions, data, strict=True) if d]
    if shown:
        ax.boxplot([d for _, d in shown], positions=[p for p, _ in shown], widths=0.5, showfliers=True)
        for p, d in shown:
            ax.scatter([p] * len(d), d, s=8, alpha=0.4, color="tab:blue")
    ax.set_xticks(positions)
    ax.set_xticklabels([s.label.replace(" ", "\n") for s in summaries], fontsize=7)
    ax.set_xlim(0.4, len(summaries) + 0.6)
    ax.set_ylabel("ticks to finish (successful runs)")
    ax.set_title(title)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def failure_strip(records: list[RunRecord], summaries: list[SettingSummary], path: Path, title: str) -> None:
    """One row per setting, one mark per seed: success, a bug (safety or a fair-setting failure), or fault-explained."""
    plt = _plt()
    labels = [s.label for s in summaries]
    row = {label: i for i, label in enumerate(labels)}
    fig, ax = plt.subplots(figsize=(9, max(2.5, 0.45 * len(labels) + 1.5)))
    marks = {
        "succeeded": ("o", "tab:green"),
        "bug": ("^", "tab:red"),
        "fault-explained": ("x", "tab:gray"),
    }
    points: dict[str, tuple[list[int], list[int]]] = {k: ([], []) for k in marks}
    for r in records:
        if r.setting not in row:
            continue
        what = {"ok": "succeeded", "bug": "bug"}.get(r.run_class, "fault-explained")
        points[what][0].append(r.seed)
        points[what][1].append(row[r.setting])
    for what, (xs, ys) in points.items():
        if xs:
            m, c = marks[what]
            ax.scatter(xs, ys, marker=m, color=c, label=what, s=28)
    ax.set_yticks(range(len(labels)))
    ax.set_yticklabels(labels, fontsize=7)
    ax.set_ylim(-0.6, len(labels) - 0.4)
    ax.set_xlabel("seed")
    ax.set_title(title)
    ax.grid(axis="x", alpha=0.2)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_campaign(records: list[RunRecord], summaries: list[SettingSummary], out_dir: Path, name: str) -> list[Path]:
    """Write the three campaign plots into out_dir; returns their paths."""
    paths = [out_dir / "success_vs_loss.png", out_dir / "ticks_to_finish.png", out_dir / "failures_by_run.png"]
    success_vs_loss(summaries, paths[0], f"{name}: success rate vs RF loss")
    ticks_distribution(summaries, paths[1], f"{name}: ticks to finish")
    failure_strip(records, summaries, paths[2], f"{name}: where failures fall")
    return paths


def plot_beacons(rows: list[PlacementSummary], path: Path, title: str) -> Path:
    """Success per placement with Wilson 95 % bars at the scenarios' vision range, and against vision range.

    Left: one bar per placement at the shipped scenarios' range (or the nearest one run). Right: one line
    per placement over every range run, with its interval as a band. The paper's claim is the 0.5 line.
    """
    plt = _plt()
    ranges = sorted({r.vision_range for r in rows})
    at = min(ranges, key=lambda v: abs(v - VISION_RANGE))
    bars = [r for r in rows if r.vision_range == at]
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 4.8), gridspec_kw={"width_ratios": [1.1, 1]})
    rates = [r.success_rate for r in bars]
    err = [
        [max(0.0, r.success_rate - r.ci95[0]) for r in bars],
        [max(0.0, r.ci95[1] - r.success_rate) for r in bars],
    ]
    colours = ["tab:red" if r.placement == "diagonal" else "tab:blue" for r in bars]
    left.bar(range(len(bars)), rates, yerr=err, capsize=4, color=colours, alpha=0.8)
    for x, y in enumerate(rates):
        left.text(x, y * 0.3, f"{y:.2f}", ha="center", color="white", fontsize=9, fontweight="bold")
    left.set_xticks(range(len(bars)))
    left.set_xticklabels([f"{r.beacons} {r.placement}" for r in bars], rotation=20)
    left.set_xlabel(f"beacons and placement, vision range {at:g}")
    others = iter(["tab:blue", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:gray", "tab:olive"])
    for name in dict.fromkeys((r.beacons, r.placement) for r in rows):
        line = [r for r in rows if (r.beacons, r.placement) == name]
        xs = [r.vision_range for r in line]
        diagonal = name[1] == "diagonal"
        colour = "tab:red" if diagonal else next(others, "black")
        width, z = (2.5, 3) if diagonal else (1.2, 2)
        label = f"{name[0]} {name[1]}"
        right.plot(xs, [r.success_rate for r in line], marker="o", label=label, color=colour, linewidth=width, zorder=z)
        lo, hi = [r.ci95[0] for r in line], [r.ci95[1] for r in line]
        right.fill_between(xs, lo, hi, alpha=0.25 if diagonal else 0.08, color=colour, zorder=1)
    right.set_xlabel("vision range")
    for ax in (left, right):
        ax.axhline(0.5, color="black", linestyle="--", linewidth=1, label="paper: over half with 2 diagonal")
        ax.set_ylim(0, 1.05)
        ax.grid(axis="y", alpha=0.3)
        ax.set_ylabel("retrievals succeeded (Wilson 95 % CI)")
    right.legend(loc="lower right", fontsize=8, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
