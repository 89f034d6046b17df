"""Terminal output of campaigns: the rich progress bar (stderr) and the per-setting table."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Protocol

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table

from coop_actors.campaign.stats import SettingSummary, wilson

__all__ = ["CampaignProgress", "Finished", "render_table"]


class Finished(Protocol):
    """What the progress bar reads of a finished run (a campaign's record, a beacon retrieval): did it succeed."""

    @property
    def ok(self) -> bool: ...


class CampaignProgress:
    """Runs done, failures so far and time left, on stderr."""

    def __init__(self, description: str, console: Console | None = None) -> None:
        self.console = console or Console(file=sys.stderr)
        self.progress = Progress(
            TextColumn("[bold]{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("failures [red]{task.fields[failures]}"),
            TextColumn("elapsed"),
            TimeElapsedColumn(),
            TextColumn("left"),
            TimeRemainingColumn(),
            console=self.console,
        )
        self.description = description
        self.task: TaskID | None = None
        self.failures = 0

    def __enter__(self) -> CampaignProgress:
        self.progress.start()
        return self

    def __exit__(self, t: type[BaseException] | None, e: BaseException | None, tb: TracebackType | None) -> None:
        self.progress.stop()

    def start(self, total: int, done: int) -> None:
        """Called once the campaign knows how many runs it has and how many were already done."""
        self.task = self.progress.add_task(self.description, total=total, completed=done, failures=0)

    def record(self, rec: Finished) -> None:
        """Called after each run is recorded."""
        self.failures += int(not rec.ok)
        if self.task is not None:
            self.progress.update(self.task, advance=1, failures=self.failures)


def _fmt(x: float | None, nd: int = 0) -> str:
    if x is None:
        return "-"
    return f"{x:.{nd}f}"


def render_table(summaries: list[SettingSummary], title: str) -> Table:
    """One row per fault setting: success with its CI, ticks, messages, help, hops, failure causes."""
    # Messages sent count RF messages; deliveries lost count (message, receiver) pairs dropped or never
    # delivered, so with four receivers a loss of 0.3 loses about 1.2 deliveries per message sent.
    t = Table(title=title, show_lines=False)
    for col, justify in (
        ("setting", "left"),
        ("runs", "right"),
        ("success (95% CI)", "right"),
        ("bugs", "right"),
        ("fault-explained", "right"),
        ("median ticks", "right"),
        ("p90 ticks", "right"),
        ("msgs sent", "right"),
        ("deliveries lost", "right"),
        ("help req", "right"),
        ("locate hops", "right"),
        ("failure causes", "left"),
        ("checkers failed", "left"),
    ):
        t.add_column(col, justify=justify)  # type: ignore[arg-type]
    for s in summaries:
        d = s.to_json()
        lo, hi = wilson(s.successes, s.runs)
        t.add_row(
            escape(s.label),
            str(s.runs),
            escape(f"{s.success_rate:.2f} [{lo:.2f}, {hi:.2f}]"),
            f"[bold red]{s.bugs}[/]" if s.bugs else "0",
            str(s.explained),
            _fmt(d["median_ticks"]),
            _fmt(d["p90_ticks"]),
            _fmt(d["rf_sent_mean"], 1),
            _fmt(d["rf_lost_mean"], 1),
            _fmt(d["help_requests_mean"], 2),
            _fmt(d["locate_hops_mean"], 2),
            ", ".join(f"{k}:{v}" for k, v in d["causes"].items()) or "-",
            ", ".join(f"{k}:{v}" for k, v in d["checkers"].items()) or "-",
        )
    return t
