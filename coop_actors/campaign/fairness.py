"""Whether a failing run is the co-op's bug or explained by its faults (pure).

The rule, as the campaign table states it:
- ``bug``: a safety violation (any safety checker, ground-truth or the world's own), or a task
  that failed in a fair setting: every link's loss below 1, any duplication or reordering,
  bounded latency, no partition in force while the task ran, and no kill, while it ran, of a
  creature the task needs (its own retriever, and the beacons that locate for it), all within
  the run's tick limit. A fleet that crashed or hung (no summary, or a harness timeout) is a bug too.
- ``fault-explained``: every other failure — a partition or a kill the task needed to survive,
  certain loss (a radio with a range loses everything beyond it, so a run with one is never fair),
  a robot fault that is always on or unbounded, a battery that ran flat (the world stops the creature),
  or an operator's doing (a task superseded or given to a sleeping creature).
"""

from __future__ import annotations

from typing import Literal

from coop_actors.campaign.checks import Verdict
from coop_actors.campaign.classify import TaskFailure
from coop_actors.campaign.context import RunContext, TaskWindow
from protocol.robot import fair_robot

__all__ = ["RunClass", "classify_run", "fair_for"]

RunClass = Literal["ok", "bug", "fault-explained"]

_OPERATOR = frozenset({"superseded", "ignored"})


def _lossless_enough(ctx: RunContext) -> bool:
    plan = ctx.plan
    return plan.loss < 1.0 and all(k.loss < 1.0 for k in plan.kinds.values()) and not plan.radio.on


def fair_for(ctx: RunContext, window: TaskWindow, flats: dict[str, int] | None = None) -> tuple[bool, str]:
    """Whether a task ran in a fair setting; if not, what made it unfair (flats: creature -> tick it ran flat)."""
    if ctx.plan.radio.on:
        return False, f"radio range {ctx.plan.radio.range:g} (certain loss beyond it)"
    if not _lossless_enough(ctx):
        return False, "certain loss"
    for p in ctx.plan.partitions:
        if p.start <= window.end and window.start < p.end:
            return False, f"partition {p.start}..{p.end} in force"
    needed = {window.creature, *ctx.beacons}
    for name in sorted(needed):
        fair, why = fair_robot(ctx.plan.robot.of(name, window.start))
        if not fair:
            return False, f"{name}'s robot faults: {why}"
    for name, t in sorted((flats or {}).items()):
        if name in needed and t <= window.end:
            return False, f"{name} ran flat at {t}"  # the world stopped it for good, as a kill
    for k in ctx.plan.kills:
        back = k.restart if k.restart is not None else ctx.max_ticks + 1
        if k.creature in needed and k.tick <= window.end and window.start < back:
            return False, f"{k.creature} killed at {k.tick}"
    return True, ""


def classify_run(
    ok: bool,
    outcome: str,
    verdicts: list[Verdict],
    failures: list[TaskFailure],
    windows: dict[tuple[str, int], TaskWindow],
    ctx: RunContext,
    flats: dict[str, int] | None = None,
) -> tuple[RunClass, str]:
    """The class of one run and the reason for it (flats: creature -> the tick its battery ran flat)."""
    if outcome in ("error", "harness_timeout", "startup_failed"):
        return "bug", f"the fleet did not finish ({outcome})"
    broken = [v for v in verdicts if not v.ok and v.kind == "safety"]
    if broken:
        v = broken[0]
        return "bug", f"safety: {v.checker} at tick {v.tick}: {v.detail}"
    if ok:
        return "ok", ""
    why_unfair = []
    for f in failures:
        if f.status == "killed" or f.reason in _OPERATOR or f.status in _OPERATOR:
            why_unfair.append(f"{f.creature} {f.kind}: {f.reason or f.status}")
            continue
        w = windows.get((f.creature, f.tick))
        fair, why = fair_for(ctx, w, flats) if w is not None else (True, "")
        if fair:
            return "bug", f"{f.creature}'s {f.kind} of {f.target} failed in a fair setting ({f.cause or f.reason})"
        why_unfair.append(f"{f.creature} {f.kind}: {why}")
    late = [v for v in verdicts if not v.ok and v.kind == "liveness"]
    if late and not why_unfair:
        v = late[0]
        fair = _lossless_enough(ctx) and not ctx.plan.partitions and not ctx.plan.kills
        if fair:
            return "bug", f"liveness: {v.checker} at tick {v.tick}: {v.detail}"
        return "fault-explained", f"liveness: {v.checker} under partitions or kills"
    return "fault-explained", "; ".join(why_unfair) or "faults"
