"""What a campaign walked: the coverage table over its runs, and the grid of ``coop faults coverage``.

Each run's summary counts its probes (``coop_actors.audit.coverage``); the table sums them over the runs and
says in how many runs each was walked, so a campaign tells what it tested, not only what failed.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable

from rich.table import Table

from coop_actors.audit.coverage import PROBES
from coop_actors.campaign.records import RunRecord

__all__ = [
    "GRID",
    "MIN_WALKS",
    "add_coverage_options",
    "coverage_csv",
    "coverage_rows",
    "coverage_table",
]

MIN_WALKS = 10  # what the built-in grid promises of every probe

# (scenario, loss axis, robot points, kills): chosen so that each probe is walked, robot faults by kind.
GRID: tuple[tuple[str, list[float], list[tuple[str, ...]], list[str]], ...] = (
    (
        "paper",
        [0.0, 0.2],
        [
            (),
            ("sonar_miss=0.1,sonar_phantom=0.05,sonar_noise=2",),
            ("vision_fail=0.2,vision_misread=0.2,vision_bias=0.02,vision_noise=3",),
            ("slip=0.2,drift=4,stall=0.03,loop_stall=0.03",),
            ("grasp_fail=0.4,tow_slip=0.03",),
            ("battery=900,recharge=1", "r1:battery=300"),
        ],
        [],
    ),
    ("rescue-restart", [0.0, 0.2], [(), ("slip=0.1,grasp_fail=0.3,tow_slip=0.02",)], []),
    ("crowded", [0.0, 0.2], [(), ("sonar_miss=0.05,stall=0.02,drift=3",), ("battery=1500,recharge=1",)], []),
    ("relay", [0.0, 0.3], [(), ("vision_fail=0.2,sonar_phantom=0.05",)], []),
    ("tug-of-war", [0.0, 0.2], [(), ("tow_slip=0.05,grasp_fail=0.3",)], []),
    ("same-target", [0.0, 0.2], [(), ("grasp_fail=0.2",)], []),
    ("paper", [0.0, 0.2, 0.3], [("stall=0.02",), ("loop_stall=0.05",)], ["r3@70"]),
)


def coverage_rows(records: Iterable[RunRecord]) -> list[tuple[str, int, int]]:
    """(probe, times walked in all, runs that walked it), the built-in probes first, robot faults after."""
    total: dict[str, int] = dict.fromkeys(PROBES, 0)
    runs: dict[str, int] = dict.fromkeys(PROBES, 0)
    for r in records:
        for probe, n in r.coverage.items():
            total[probe] = total.get(probe, 0) + n
            runs[probe] = runs.get(probe, 0) + (n > 0)
    return [(p, total[p], runs[p]) for p in sorted(total, key=lambda p: (p.startswith("robot "), p))]


def coverage_table(records: list[RunRecord], title: str) -> Table:
    table = Table(title=title)
    for col in ("probe", "walked", "in runs", ""):
        table.add_column(col, justify="left" if col in ("probe", "") else "right")
    for probe, n, runs in coverage_rows(records):
        table.add_row(probe, str(n), str(runs), "" if n >= MIN_WALKS else f"under {MIN_WALKS}")
    return table


def coverage_csv(records: list[RunRecord]) -> str:
    lines = ["probe,walked,runs"]
    lines += [f"{p},{n},{runs}" for p, n, runs in coverage_rows(records)]
    return "\n".join(lines) + "\n"


def add_coverage_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--seeds", default="1..3", help="seeds of every point (default 1..3)")
    p.add_argument("--workers", type=int, default=None, help="runs at once (default: one per core)")
    p.add_argument("--out", default="coverage-out", metavar="DIR", help="results folder (default coverage-out)")
    p.add_argument("--resume", action="store_true", help="skip runs already in DIR")
    p.add_argument("--engine", choices=("inproc", "fleet"), default="inproc", help="inproc (default) or fleet")
    p.add_argument("--json", action="store_true", help="tables on stderr")
