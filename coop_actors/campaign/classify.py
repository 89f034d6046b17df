"""Why a task failed, read from its events and the run's faults (pure).

Causes, most specific first: killed, ignored, superseded, brain_error, cut_off_from_beacons (every
locate attempt fell in a partition that left no two-way chain to a beacon), no_beacon_line_of_sight,
target_never_located, help_never_arrived (asked, nobody claimed), stuck_without_help (helpers came,
it stayed stuck), waiting_for_help (still waiting at the end), out_of_ticks.
"""

from __future__ import annotations

from typing import Any

from coop_actors.campaign.context import RunContext, TaskWindow, cut_off_from, task_windows

__all__ = ["CAUSES", "classify_task", "failures"]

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


def _help_cause(creature: str, window: TaskWindow, all_events: list[dict[str, Any]]) -> str:
    claimed = [
        e
        for e in all_events
        if e["kind"] == "help_claimed" and e.get("other") == creature and window.start <= e["tick"] <= window.end
    ]
    return "stuck_without_help" if claimed else "help_never_arrived"


def classify_task(window: TaskWindow, summary: dict[str, Any], ctx: RunContext) -> str:
    """The cause of one failed task."""
    t = window.task
    creature = window.creature
    status, reason = t.get("status"), t.get("reason") or ""
    if status == "killed" or reason == "killed":
        return "killed"
    if status == "ignored":
        return "ignored"
    if reason == "superseded":
        return "superseded"
    all_events: list[dict[str, Any]] = summary.get("events", [])
    evs = [e for e in all_events if e["creature"] == creature and window.start <= e["tick"] <= window.end]
    kinds = {e["kind"] for e in evs}
    if "brain_error" in kinds:
        return "brain_error"
    if reason in ("stuck_without_help", "help_never_arrived"):
        return _help_cause(creature, window, all_events)
    if t.get("kind") != "move" and "located" not in kinds:
        attempts = [window.start] + [e["tick"] for e in evs if e["kind"] == "locate_failed"]
        if ctx.beacons and all(cut_off_from(ctx, creature, ctx.beacons, a) for a in attempts):
            return "cut_off_from_beacons"
        obstructed = any(str(e.get("reason", "")).startswith("obstructed") for e in evs if e["kind"] == "locate_failed")
        if obstructed or reason == "no_beacon_line_of_sight":
            return "no_beacon_line_of_sight"
        return "target_never_located"
    if reason in ("no_beacon_line_of_sight", "target_never_located"):
        return reason
    asked = [e["tick"] for e in evs if e["kind"] == "help_requested"]
    if reason == "out_of_ticks" and asked:
        ended = [e["tick"] for e in evs if e["kind"] in ("help_received", "help_withdrawn", "help_timeout")]
        if not ended or max(ended) < max(asked):
            return "waiting_for_help"
    return reason or "out_of_ticks"


def failures(summary: dict[str, Any], ctx: RunContext) -> list[dict[str, Any]]:
    """Each task that did not succeed, with the world's reason and the classified cause."""
    out: list[dict[str, Any]] = []
    for w in task_windows(summary):
        if not w.failed:
            continue
        t = w.task
        out.append(
            {
                "creature": t["creature"],
                "kind": t["kind"],
                "target": t["target"],
                "status": t["status"],
                "reason": t.get("reason", ""),
                "cause": classify_task(w, summary, ctx),
                "tick": w.end,
            }
        )
    return out
