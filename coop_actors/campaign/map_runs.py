"""``coop faults maps``: the reactive co-op against space maps, run, summarised with 95 % intervals, and plotted."""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import sys
import time
from pathlib import Path

import msgspec
from msgspec import Struct
from rich.table import Table

from coop_actors.campaign.maps import LOSSES, MAX_TICKS, NAVIGATIONS, MapRun, run_map
from coop_actors.campaign.plots import _plt
from coop_actors.campaign.pool import run_pool
from coop_actors.campaign.report import CampaignProgress
from coop_actors.campaign.stats import percentile, wilson

__all__ = ["MapRow", "Paired", "add_maps_options", "maps_command", "pair_maps", "plot_maps", "summarise_maps"]


class MapRow(Struct, frozen=True, kw_only=True):
    """One condition (navigation, loss, robot faults, mischief) over every layout: success and what it cost."""

    navigation: str
    loss: float
    robot: bool
    mischief: bool
    runs: int
    successes: int
    success_rate: float
    ci95: tuple[float, float]
    median_ticks: float | None  # of the successful retrievals
    help_requests: tuple[float, float]  # mean a run, and the half-width of its 95 % interval
    stuck: tuple[float, float]
    rf_bytes: tuple[float, float]
    ops_per_tick: tuple[float, float]
    state_bytes: tuple[float, float]  # the largest memory a retriever kept, mean over runs
    map_error: float | None = None  # median of the runs' median map errors at plan time
    map_stale: float | None = None  # mean share of map entries more than 20 units off when a path was planned
    map_age: float | None = None  # median of the runs' median ages (ticks since seen) of those entries
    violations: int = 0


class Paired(Struct, frozen=True, kw_only=True):
    """One condition, layout by layout: where one navigation finished and the other did not (McNemar's test)."""

    loss: float
    robot: bool
    mischief: bool
    layouts: int
    map_only: int  # layouts the map-guided r1 finished and the reactive one did not
    reactive_only: int
    both: int
    map_faster: int  # of those both finished, the layouts where the map-guided run took fewer ticks
    p_value: float  # exact two-sided McNemar test on map_only against reactive_only


def pair_maps(runs: list[MapRun]) -> list[Paired]:
    """Each condition's layouts paired across the two navigations (the same layout, seed and faults)."""
    by: dict[tuple[bool, bool, float], dict[tuple[int, str], MapRun]] = {}
    for r in runs:
        by.setdefault((r.robot, r.mischief, r.loss), {})[(r.layout, r.navigation)] = r
    out = []
    for (robot, mischief, loss), d in sorted(by.items()):
        layouts = sorted({i for i, nav in d if (i, "map") in d and (i, "reactive") in d})
        pairs = [(d[(i, "reactive")], d[(i, "map")]) for i in layouts]
        mo = sum(1 for a, b in pairs if b.ok and not a.ok)
        ro = sum(1 for a, b in pairs if a.ok and not b.ok)
        both = [(a, b) for a, b in pairs if a.ok and b.ok]
        n = mo + ro
        p = min(1.0, 2 * sum(math.comb(n, k) for k in range(min(mo, ro) + 1)) / 2**n) if n else 1.0
        out.append(
            Paired(
                loss=loss, robot=robot, mischief=mischief, layouts=len(layouts), map_only=mo, reactive_only=ro,
                both=len(both), map_faster=sum(1 for a, b in both if b.ticks < a.ticks), p_value=round(p, 4),
            )
        )  # fmt: skip
    return out


def render_paired(rows: list[Paired], title: str) -> Table:
    t = Table(title=title)
    for col in ("faults", "mischief", "layouts", "map done, reactive not", "reactive done, map not", "both done",
                "map faster", "McNemar p"):  # fmt: skip
        t.add_column(col)
    for r in rows:
        faults = f"loss {r.loss:g}" + (" robot" if r.robot else "")
        cells = (r.layouts, r.map_only, r.reactive_only, r.both, r.map_faster)
        t.add_row(faults, "yes" if r.mischief else "no", *map(str, cells), f"{r.p_value:.3f}")
    return t


def _mean_ci(xs: list[float]) -> tuple[float, float]:
    if not xs:
        return (0.0, 0.0)
    m = statistics.fmean(xs)
    half = 1.96 * statistics.stdev(xs) / math.sqrt(len(xs)) if len(xs) > 1 else 0.0
    return (round(m, 2), round(half, 2))


def summarise_maps(runs: list[MapRun]) -> list[MapRow]:
    """One row per condition, navigations side by side."""
    conditions = {(r.robot, r.mischief, r.loss, r.navigation) for r in runs}
    keys = sorted(conditions, key=lambda k: (k[0], k[1], k[2], NAVIGATIONS.index(k[3])))
    rows = []
    for robot, mischief, loss, nav in keys:
        rs = [r for r in runs if (r.robot, r.mischief, r.loss, r.navigation) == (robot, mischief, loss, nav)]
        ok = sum(r.ok for r in rs)
        lo, hi = wilson(ok, len(rs))
        errors = [r.map_error for r in rs if r.map_error is not None]
        stale = [r.map_stale for r in rs if r.map_stale is not None]
        ages = [r.map_age for r in rs if r.map_age is not None]
        rows.append(
            MapRow(
                navigation=nav,
                loss=loss,
                robot=robot,
                mischief=mischief,
                runs=len(rs),
                successes=ok,
                success_rate=round(ok / len(rs), 4),
                ci95=(round(lo, 4), round(hi, 4)),
                median_ticks=percentile([r.ticks for r in rs if r.ok], 50),
                help_requests=_mean_ci([r.help_requests for r in rs]),
                stuck=_mean_ci([r.stuck for r in rs]),
                rf_bytes=_mean_ci([r.rf_bytes for r in rs]),
                ops_per_tick=_mean_ci([r.ops_per_tick for r in rs]),
                state_bytes=_mean_ci([r.state_bytes for r in rs]),
                map_error=percentile(errors, 50),
                map_stale=round(statistics.fmean(stale), 3) if stale else None,
                map_age=percentile(ages, 50),
                violations=sum(r.violations for r in rs),
            )
        )
    return rows


Job = tuple[int, str, float, bool]


def _run(ns: argparse.Namespace, jobs: list[Job], prog: CampaignProgress) -> list[MapRun]:
    calls = [(ns.seed, i, nav, loss, robot, ns.max_ticks) for i, nav, loss, robot in jobs]
    return run_pool(run_map, calls, ns.workers, prog)


def _cell(v: tuple[float, float], nd: int = 1) -> str:
    return f"{v[0]:.{nd}f} ±{v[1]:.{nd}f}"


def _staleness(r: MapRow) -> str:
    if r.map_error is None or r.map_stale is None or r.map_age is None:
        return "-"
    return f"{r.map_error:.0f} ({r.map_stale:.2f} off), {r.map_age:.0f}"


def render_maps(rows: list[MapRow], title: str) -> Table:
    """The experiment's table: one row per condition, reactive and map one above the other."""
    t = Table(title=title)
    for col in (
        "faults",
        "mischief",
        "navigation",
        "runs",
        "success (95% CI)",
        "median ticks",
        "help",
        "stuck",
        "RF bytes",
        "ops/tick",
        "state bytes",
        "map error, age",
    ):
        t.add_column(col)
    for r in rows:
        faults = f"loss {r.loss:g}" + (" robot" if r.robot else "")
        t.add_row(
            faults,
            "yes" if r.mischief else "no",
            r.navigation,
            str(r.runs),
            f"{r.success_rate:.2f} [{r.ci95[0]:.2f}, {r.ci95[1]:.2f}]",
            f"{r.median_ticks:.0f}" if r.median_ticks is not None else "-",
            _cell(r.help_requests, 2),
            _cell(r.stuck, 2),
            _cell(r.rf_bytes, 0),
            _cell(r.ops_per_tick),
            _cell(r.state_bytes, 0),
            _staleness(r),
        )
    return t


def plot_maps(rows: list[MapRow], path: Path, title: str) -> Path:
    """Against loss, reactive against map, with and without mischief: success, ticks, help requests, RF bytes."""
    plt = _plt()
    fig, axes = plt.subplots(1, 4, figsize=(19, 4.6))
    styles = {
        ("reactive", False): ("tab:blue", "-"),
        ("reactive", True): ("tab:blue", "--"),
        ("map", False): ("tab:red", "-"),
        ("map", True): ("tab:red", "--"),
    }
    for (nav, mischief), (colour, dash) in styles.items():
        line = [r for r in rows if r.navigation == nav and r.mischief == mischief and not r.robot]
        if not line:
            continue
        xs = [r.loss for r in line]
        label = f"{nav}{', operator mischief' if mischief else ''}"
        axes[0].plot(xs, [r.success_rate for r in line], dash, marker="o", color=colour, label=label)
        axes[0].fill_between(xs, [r.ci95[0] for r in line], [r.ci95[1] for r in line], color=colour, alpha=0.1)
        axes[1].plot(xs, [r.median_ticks or 0 for r in line], dash, marker="o", color=colour, label=label)
        for ax, key in ((axes[2], "help_requests"), (axes[3], "rf_bytes")):
            mean = [getattr(r, key)[0] for r in line]
            half = [getattr(r, key)[1] for r in line]
            ax.errorbar(xs, mean, yerr=half, fmt=dash, marker="o", color=colour, capsize=3, label=label)
    axes[0].set_ylabel("retrievals done (Wilson 95 % CI)")
    axes[0].set_ylim(0.5, 1.0)
    axes[1].set_ylabel("median ticks to finish (those done)")
    axes[2].set_ylabel("help requests a run (mean, 95 % CI)")
    axes[2].set_ylim(bottom=0)
    axes[3].set_ylabel("RF bytes a run, all creatures (mean, 95 % CI)")
    for ax in axes:
        ax.set_xlabel("message loss")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def add_maps_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--layouts", type=int, default=400, help="random layouts (default 400; every other has mischief)")
    p.add_argument("--seed", type=int, default=1, help="seed of the layouts (default 1)")
    p.add_argument(
        "--losses",
        default=",".join(f"{v:g}" for v in LOSSES),
        metavar="P[,P...]",
        help="message loss rates, each run on every layout (default 0,0.2,0.4)",
    )
    p.add_argument("--robot", action="store_true", help="also run every layout at loss 0.2 with robot faults")
    p.add_argument("--max-ticks", type=int, default=MAX_TICKS, help=f"tick limit per retrieval ({MAX_TICKS})")
    p.add_argument("--workers", type=int, default=None, help="runs at once (default: one per core)")
    p.add_argument("--out", default="maps-out", metavar="DIR", help="results folder (default maps-out)")
    p.add_argument("--plot", default=None, metavar="PNG", help="where the plot goes (default DIR/maps.png)")
    p.add_argument("--json", action="store_true", help="print one JSON object per condition")
    p.add_argument("--report", action="store_true", help="summarise DIR/maps.jsonl again (tables, plot); run nothing")


def maps_command(ns: argparse.Namespace) -> int:
    """``coop faults maps``: run the experiment, write maps.jsonl and maps.csv, print the table, plot it."""
    from coop_actors.campaign.commands import _workers, console_for
    from protocol.errors import ScenarioError
    from protocol.notation import parse_list, parse_probability

    if ns.layouts < 1:
        raise ScenarioError(f"--layouts: {ns.layouts} must be >= 1")
    losses = sorted(parse_list(ns.losses, "--losses", parse_probability))
    ns.workers = _workers(ns.workers)
    out = Path(ns.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    if ns.report:
        # Summarise a finished experiment again: its runs as they were recorded, nothing rerun.
        if not (out / "maps.jsonl").exists():
            raise ScenarioError(f"--report: {out / 'maps.jsonl'} does not exist")
        decoder = msgspec.json.Decoder(MapRun)
        runs = [decoder.decode(line) for line in (out / "maps.jsonl").read_bytes().splitlines() if line.strip()]
        ns.layouts = len({r.layout for r in runs})
    else:
        conditions = [(loss, False) for loss in losses] + ([(0.2, True)] if ns.robot else [])
        jobs = [(i, nav, loss, robot) for loss, robot in conditions for i in range(ns.layouts) for nav in NAVIGATIONS]
        with CampaignProgress(f"maps, {ns.workers} workers") as prog:
            prog.start(len(jobs), 0)
            runs = _run(ns, jobs, prog)
        encoder = msgspec.json.Encoder()
        with open(out / "maps.jsonl", "wb") as f:
            for r in runs:
                f.write(encoder.encode(r) + b"\n")
    rows = summarise_maps(runs)
    paired = pair_maps(runs)
    for name, items, cls in (("maps.csv", rows, MapRow), ("maps_paired.csv", paired, Paired)):
        with open(out / name, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow([*cls.__struct_fields__])
            for item in items:
                w.writerow([getattr(item, k) for k in cls.__struct_fields__])
    title = f"space maps: {ns.layouts} layouts, seed {ns.seed}"
    plot = plot_maps(rows, Path(ns.plot) if ns.plot else out / "maps.png", title)
    con = console_for(ns.json)
    con.print(render_maps(rows, title))
    con.print(render_paired(paired, f"{title}: the same layouts, paired"))
    tables = f"{out / 'maps.csv'} {out / 'maps_paired.csv'}"
    con.print(f"results {out / 'maps.jsonl'}  tables {tables}  plot {plot}", markup=False)
    done = "summarised again" if ns.report else f"in {time.monotonic() - t0:.0f} s"
    sys.stderr.write(f"{len(runs)} retrievals {done}\n")
    if ns.json:
        for row in rows:
            sys.stdout.write(msgspec.json.encode(row).decode() + "\n")
    return 1 if any(r.violations for r in rows) else 0
