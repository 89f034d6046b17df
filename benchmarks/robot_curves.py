"""Robustness curves: each robot-fault kind alone, swept over its levels, on three scenarios.

``python benchmarks/robot_curves.py [--seeds 1..5] [--max-ticks 1200] [--out DIR]`` runs, in-process, one
campaign per scenario whose robot axis is every (kind, level) below plus the perfect robot, each with
the seeds. It prints, per kind and level, each scenario's success rate with its 95 % (Wilson) interval
and the mean ticks of the successful runs with theirs, and plots both (``docs/robot-faults.png``).
Runs stop at --max-ticks, so a co-op that is merely slow shows as failing there: the table says so.
"""

from __future__ import annotations

import argparse
import asyncio
import logging
import math
import statistics
import sys
import tempfile
from pathlib import Path

from coop_actors.campaign.records import RunRecord
from coop_actors.campaign.runner import default_workers, run_campaign
from coop_actors.campaign.settings import campaign_plan
from coop_actors.campaign.stats import wilson
from coop_actors.logs import configure_logging
from coop_actors.scenarios import resolve_scenario
from protocol.notation import parse_seeds

SCENARIOS = ("paper", "crowded", "blocked-path")
RATES = (0.1, 0.3, 0.5, 0.8)
SWEEP: dict[str, tuple[float, ...]] = {
    "sonar_miss": RATES,
    "sonar_phantom": RATES,
    "sonar_noise": (2, 5, 10, 20),
    "vision_fail": RATES,
    "vision_misread": (0.1, 0.2, 0.35, 0.5),
    "vision_noise": (3, 10, 25, 50),
    "slip": RATES,
    "drift": (5, 15, 30, 60),
    "stall": (0.02, 0.05, 0.1, 0.2),
    "grasp_fail": RATES,
    "tow_slip": (0.02, 0.05, 0.1, 0.2),
    "loop_stall": (0.05, 0.1, 0.2, 0.4),
}


def points() -> list[tuple[str, ...]]:
    """The robot axis: the perfect robot, then every kind at every level."""
    return [()] + [(f"{kind}={level:g}",) for kind, levels in SWEEP.items() for level in levels]


def _interval(xs: list[int]) -> tuple[float, float, float]:
    """Mean with a normal 95 % interval (the mean alone for fewer than two)."""
    if not xs:
        return math.nan, math.nan, math.nan
    m = statistics.fmean(xs)
    if len(xs) < 2:
        return m, m, m
    half = 1.96 * statistics.stdev(xs) / math.sqrt(len(xs))
    return m, m - half, m + half


def curves(by: dict[str, list[RunRecord]]) -> dict[tuple[str, str], list[tuple[float, int, int, list[int]]]]:
    """(scenario, kind) -> [(level, successes, runs, ticks of the successes)], level 0 the perfect robot."""
    out: dict[tuple[str, str], list[tuple[float, int, int, list[int]]]] = {}
    for name, records in by.items():
        at: dict[tuple[str, ...], list[RunRecord]] = {}
        for r in records:
            at.setdefault(tuple(r.settings.robot), []).append(r)
        base = at.get((), [])
        for kind, levels in SWEEP.items():
            rows = [(0.0, base)] + [(float(lv), at.get((f"{kind}={lv:g}",), [])) for lv in levels]
            out[(name, kind)] = [
                (lv, sum(r.outcome == "done" for r in rs), len(rs), [r.ticks for r in rs if r.outcome == "done"])
                for lv, rs in rows
            ]
    return out


def table(c: dict[tuple[str, str], list[tuple[float, int, int, list[int]]]]) -> None:
    print(f"{'kind':<15} {'level':>6}  " + "  ".join(f"{s:<34}" for s in SCENARIOS))
    for kind in SWEEP:
        for i, (lv, *_rest) in enumerate(c[(SCENARIOS[0], kind)]):
            cells = []
            for s in SCENARIOS:
                _, ok, n, ticks = c[(s, kind)][i]
                lo, hi = wilson(ok, n)
                m, tlo, thi = _interval(ticks)
                t = f"{m:.0f} [{tlo:.0f},{thi:.0f}]" if ticks else "-"
                cells.append(f"{ok:>2}/{n:<2} [{lo:.2f},{hi:.2f}] {t:<16}")
            print(f"{kind:<15} {lv:>6g}  " + "  ".join(f"{x:<34}" for x in cells))


def plot(c: dict[tuple[str, str], list[tuple[float, int, int, list[int]]]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 4, figsize=(16, 11), constrained_layout=True)
    colours = dict(zip(SCENARIOS, ("tab:blue", "tab:orange", "tab:green"), strict=True))
    for ax, kind in zip(axes.flat, SWEEP, strict=True):
        twin = ax.twinx()
        span = max(SWEEP[kind])
        for k, s in enumerate(SCENARIOS):
            rows = c[(s, kind)]
            # Each scenario a little to the side of the others, so equal values do not hide one another.
            xs = [lv + (k - 1) * 0.015 * span for lv, *_ in rows]
            rate = [ok / n if n else math.nan for _, ok, n, _ in rows]
            ci = [wilson(ok, n) for _, ok, n, _ in rows]
            ax.errorbar(
                xs,
                rate,
                yerr=[
                    [r - lo for r, (lo, _) in zip(rate, ci, strict=True)],
                    [hi - r for r, (_, hi) in zip(rate, ci, strict=True)],
                ],
                color=colours[s],
                marker="o",
                capsize=3,
                label=f"{s}: success",
            )
            means = [_interval(t) for *_, t in rows]
            twin.errorbar(
                xs,
                [m for m, _, _ in means],
                yerr=[[m - lo for m, lo, _ in means], [hi - m for m, _, hi in means]],
                color=colours[s],
                linestyle="--",
                marker="x",
                capsize=2,
                alpha=0.6,
                label=f"{s}: ticks",
            )
        ax.set_title(kind)
        ax.set_ylim(-0.05, 1.05)
        ax.set_xlabel("level")
        ax.set_ylabel("success rate (solid)")
        twin.set_ylabel("ticks to finish (dashed)")
    handles, labels = axes.flat[0].get_legend_handles_labels()
    twin_handles, twin_labels = axes.flat[0].figure.axes[-1].get_legend_handles_labels()
    handles, labels = handles + twin_handles, labels + twin_labels
    fig.legend(handles, labels, loc="lower center", ncol=3, bbox_to_anchor=(0.5, -0.03))
    fig.suptitle("Each robot fault alone: success rate and ticks to finish, 95 % intervals")
    fig.savefig(path, dpi=80, bbox_inches="tight")
    plt.close(fig)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", default="1..5")
    p.add_argument("--max-ticks", type=int, default=1200)
    p.add_argument("--workers", type=int, default=0)
    p.add_argument("--plot", type=Path, default=Path("docs/robot-faults.png"))
    p.add_argument("--out", type=Path, default=None, help="results folder (default: a temporary one)")
    ns = p.parse_args()
    configure_logging(False, logging.ERROR)
    seeds = parse_seeds(ns.seeds)
    by: dict[str, list[RunRecord]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        out = ns.out or Path(tmp)
        for name in SCENARIOS:
            sc = resolve_scenario(name)
            plan = campaign_plan(name, sc, seeds, robots=points(), max_ticks=ns.max_ticks)
            workers = ns.workers or default_workers()
            by[name] = list(asyncio.run(run_campaign(plan, sc, out / name, workers, engine="inproc")).records)
    c = curves(by)
    print(f"{len(seeds)} seeds a point, runs stopped at {ns.max_ticks} ticks; successes/runs [95 %], mean ticks [95 %]")
    table(c)
    plot(c, ns.plot)
    print(f"wrote {ns.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
