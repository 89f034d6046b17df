"""Why a task failed, read from its events and the run's faults (pure).

Causes, most specific first: killed, ignored, superseded, brain_error, cut_off_from_beacons (every
locate attempt fell in a partition that left no two-way chain to a beacon), no_beacon_line_of_sight,
target_never_located, help_never_arrived (asked, nobody claimed), stuck_without_help (helpers came,
it stayed stuck), waiting_for_help (still waiting at the end), out_of_ticks.
"""

from __future__ import annotations

from msgspec import Struct

from coop_actors.campaign.context import RunContext, TaskWindow, cut_off_from, task_windows
from protocol.messages import Event
from protocol.summary import RunSummary

__all__ = ["CAUSES", "TaskFailure", "classify_task", "failures"]

CAUSES = (
    "killed",
    "ignored",
    "superseded",
    "brain_error",
    "cut_off_from_beacons",
    "no_beacon_line_of_sight",
    "target_never_located",
    "help_never_arrived",
    "stuck_without_help",
    "waiting_for_help",
    "out_of_ticks",
    "run_error",
)


class TaskFailure(Struct, frozen=True, kw_only=True):
    """A task that did not succeed: the task, the world's reason, the classified cause and its end tick."""

    creature: str
    kind: str
    target: str
    status: str
    reason: str = ""
    cause: str = ""
    tick: int = 0


def _help_cause(creature: str, window: TaskWindow, all_events: list[Event]) -> str:
    claimed = [
        e
        for e in all_events
        if e.kind == "help_claimed" and e.other == creature and window.start <= e.tick <= window.end
    ]
    return "stuck_without_help" if claimed else "help_never_arrived"


def classify_task(window: TaskWindow, summary: RunSummary, ctx: RunContext) -> str:
    """The cause of one failed task."""
    t = window.task
    creature = window.creature
    status, reason = t.status, t.reason
    if status == "killed" or reason == "killed":
        return "killed"
    if status == "ignored":
        return "ignored"
    if reason == "superseded":
        return "superseded"
    all_events = summary.events
    evs = [e for e in all_events if e.creature == creature and window.start <= e.tick <= window.end]
    kinds = {e.kind for e in evs}
    if "brain_error" in kinds:
        return "brain_error"
    if reason in ("stuck_without_help", "help_never_arrived"):
        return _help_cause(creature, window, all_events)
    if t.kind != "move" and "located" not in kinds:
        attempts = [window.start] + [e.tick for e in evs if e.kind == "locate_failed"]
        if ctx.beacons and all(cut_off_from(ctx, creature, ctx.beacons, a) for a in attempts):
            return "cut_off_from_beacons"
        obstructed = any((e.reason or "").startswith("obstructed") for e in evs if e.kind == "locate_failed")
        if obstructed or reason == "no_beacon_line_of_sight":
            return "no_beacon_line_of_sight"
        return "target_never_located"
    if reason in ("no_beacon_line_of_sight", "target_never_located"):
        return reason
    asked = [e.tick for e in evs if e.kind == "help_requested"]
    if reason == "out_of_ticks" and asked:
        ended = [e.tick for e in evs if e.kind in ("help_received", "help_withdrawn", "help_timeout")]
        if not ended or max(ended) < max(asked):
            return "waiting_for_help"
    return reason or "out_of_ticks"


def failures(summary: RunSummary, ctx: RunContext) -> list[TaskFailure]:
    """Each task that did not succeed, with the world's reason and the classified cause."""
    return [
        TaskFailure(
            creature=w.task.creature,
            kind=w.task.kind,
            target=w.task.target,
            status=w.task.status,
            reason=w.task.reason,
            cause=classify_task(w, summary, ctx),
            tick=w.end,
        )
        for w in task_windows(summary)
        if w.failed
    ]
