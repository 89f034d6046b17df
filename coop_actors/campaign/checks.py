"""Checkers over one run's summary and its fault plan (pure): safety every tick, liveness within bounds.

Safety: one_holder, no_overlap, inside_area (the world checks them on every tick), rf_delivery (the
world's ledger recomputes every injector decision), no_exception (no process died other than by a
scheduled SIGKILL, no brain raised), asleep_acting (no task or help taken while asleep).
Liveness: locate_answered, help_wait and task_ends, each against a bound derived from the protocol's
own timeouts, so a verdict means the protocol broke its promise, not that the run was slow.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Literal

from msgspec import Struct

from coop_actors.behaviours.tunables import (
    CLAIM_WAIT,
    HOP_RETRIES,
    HOP_TIMEOUT,
    LOCATE_RETRY_EVERY,
    LOCATE_RETRY_MAX,
    PROGRESS_TIMEOUT,
    RELAY_TTL,
    RELOCATE_EVERY,
    REQUEST_RESENDS,
)
from coop_actors.campaign.context import RunContext, task_windows
from protocol.kinds import EventKind
from protocol.messages import Event
from protocol.summary import CheckResult, RunSummary

__all__ = ["SAFETY", "Bounds", "Verdict", "bounds_for", "check_run", "failed_verdicts"]

SAFETY = ("one_holder", "no_overlap", "inside_area", "rf_delivery", "no_exception", "asleep_acting")
LIVENESS = ("locate_answered", "help_wait", "task_ends")

_TASK_END: frozenset[EventKind] = frozenset(
    {"task_done", "task_failed", "help_done", "task_started", "killed", "restarted"}
)
_HELP_END: frozenset[EventKind] = frozenset(
    {"help_received", "help_withdrawn", "help_timeout", "help_requested", *_TASK_END}
)
_ACTING: frozenset[EventKind] = frozenset({"task_started", "help_claimed"})


@dataclass(frozen=True, slots=True)
class Bounds:
    """Liveness bounds in ticks."""

    locate: int
    help_wait: int
    settle: int


def bounds_for(ctx: RunContext) -> Bounds:
    """Bounds from the protocol's timeouts and the size of the work area."""
    # locate: the requester gives each other creature HOP_TIMEOUT x (HOP_RETRIES + 1) ticks (RELAY_TTL at
    # most in all), plus a re-locate's own delay and one more hop of slack. help_wait: every claim wait, a
    # locate, a helper crossing the area at normal speed, one progress timeout. settle: after the last
    # fault, a task gets a help wait and a locate again to end by itself.
    n = max(2, len(ctx.kinds))
    locate = min(RELAY_TTL, (n - 1) * HOP_TIMEOUT * (HOP_RETRIES + 1)) + RELOCATE_EVERY + HOP_TIMEOUT
    crossing = int(2 * ctx.radius / max(ctx.speed, 1.0)) + 1
    help_wait = CLAIM_WAIT * (REQUEST_RESENDS + 1) + locate + crossing + PROGRESS_TIMEOUT
    return Bounds(locate=locate, help_wait=help_wait, settle=help_wait + locate)


class Verdict(Struct, frozen=True, omit_defaults=True):
    """One checker's finding on one run: ok, or the first tick it failed at and why (as in results.jsonl)."""

    checker: str
    kind: Literal["safety", "liveness"]
    ok: bool
    tick: int | None = None
    detail: str = ""
    count: int = 0


def _verdict(checker: str, kind: Literal["safety", "liveness"], found: list[tuple[int, str]]) -> Verdict:
    if not found:
        return Verdict(checker, kind, True)
    found.sort()
    tick, detail = found[0]
    return Verdict(checker, kind, False, tick, detail, len(found))


def _found(result: CheckResult) -> list[tuple[int, str]]:
    return [(v.tick, v.detail) for v in result.violations]


def _world_checks(summary: RunSummary) -> list[Verdict]:
    by: dict[str, list[tuple[int, str]]] = {"one_holder": [], "no_overlap": [], "inside_area": []}
    for v in summary.checks.safety.violations:
        by.setdefault(v.checker, []).append((v.tick, v.detail))
    out = [_verdict(name, "safety", found) for name, found in by.items()]
    out.append(_verdict("rf_delivery", "safety", _found(summary.checks.rf_delivery)))
    return out


def _no_exception(summary: RunSummary) -> Verdict:
    events = summary.events
    found = [(e.tick, f"{e.creature}'s brain raised {e.reason}") for e in events if e.kind == "brain_error"]
    # Each scheduled kill that happened accounts for one SIGKILLed incarnation of that creature.
    allowed = Counter(e.creature for e in events if e.kind == "killed")
    for p in summary.processes:
        code = p.exit_code
        if code in (0, None):
            continue
        name = p.name.split(".")[0]
        if p.role == "creature" and code == -9 and allowed[name] > 0:
            allowed[name] -= 1
            continue
        how = f"signal {-code}" if code < 0 else f"exit code {code}"
        found.append((summary.ticks, f"{p.role} {p.name} (pid {p.pid}) ended by {how}"))
    return _verdict("no_exception", "safety", found)


def _asleep_acting(summary: RunSummary, ctx: RunContext) -> Verdict:
    # Asleep strictly between the sleep tick and the wakeup tick: commands of one tick apply in their order.
    spans: dict[str, list[tuple[int, int]]] = {}
    since: dict[str, int] = {}
    for tick, creature, asleep in sorted(ctx.sleeps):
        if asleep:
            since.setdefault(creature, tick)
        elif creature in since:
            spans.setdefault(creature, []).append((since.pop(creature), tick))
    for creature, tick in since.items():
        spans.setdefault(creature, []).append((tick, 10**9))
    found = [
        (e.tick, f"{e.creature} {e.kind} while asleep (slept at {a})")
        for e in summary.events
        if e.kind in _ACTING
        for a, b in spans.get(e.creature, [])
        if a < e.tick < b
    ]
    return _verdict("asleep_acting", "safety", found)


def _by_creature(events: Iterable[Event]) -> dict[str, list[Event]]:
    out: dict[str, list[Event]] = {}
    for e in events:
        out.setdefault(e.creature, []).append(e)
    return out


def _next_locate(kind: EventKind, fails: int, e: Event | None) -> int:
    """The longest a retriever may wait after a locate's answer before it asks again (the brain's backoff)."""
    if kind == "located":
        return RELOCATE_EVERY
    if e is not None and (e.reason or "").startswith("obstructed"):
        return LOCATE_RETRY_EVERY  # an obstructed view is asked again at the plain interval
    return min(LOCATE_RETRY_MAX, LOCATE_RETRY_EVERY << min(fails, 8))


def _locate_answered(summary: RunSummary, ctx: RunContext, bound: int) -> Verdict:
    """A retriever that needs its target's place hears an answer (found or a definite failure) within bound."""
    found: list[tuple[int, str]] = []
    last = summary.ticks
    for creature, evs in _by_creature(summary.events).items():
        if ctx.kinds.get(creature) != "retriever":
            continue
        since: int | None = None  # the latest tick by which a locate must have been asked
        fails = 0  # failed locates since the last success: a target nobody sees is asked for less often
        steps: list[tuple[EventKind | None, int, Event | None]] = [(e.kind, e.tick, e) for e in evs]
        for k, t, e in [*steps, (None, last, None)]:  # None: the end of the run
            if since is not None and k in ("located", "locate_failed", None) and t - since > bound:
                found.append((since + bound, f"{creature} waited {t - since} ticks for a locate answer"))
            if k in ("located", "locate_failed"):
                # The next locate (a re-locate, or a retry after a failure) is due within these delays.
                fails = 0 if k == "located" else fails + 1
                since = t + _next_locate(k, fails, e) if since is not None else None
            elif (k == "task_started" and e is not None and e.reason == "retrieve") or k == "help_claimed":
                since = t
            elif k in _TASK_END or k == "grasped":
                since = None
            elif k == "released" and since is None and _in_task(evs, t):
                since = t
    return _verdict("locate_answered", "liveness", found)


def _in_task(evs: list[Event], tick: int) -> bool:
    """Whether the creature still had a retrieval going at tick (a release that is not the end of one)."""
    open_ = False
    for e in evs:
        if e.tick > tick:
            break
        if e.kind in ("task_started", "help_claimed"):
            open_ = True
        elif e.kind in _TASK_END:
            open_ = False
    return open_


def _help_wait(summary: RunSummary, bound: int) -> Verdict:
    """Every help request ends (help received, withdrawn, timed out, or the task ended) within bound."""
    found: list[tuple[int, str]] = []
    last = summary.ticks
    for creature, evs in _by_creature(summary.events).items():
        asked: int | None = None
        for e in evs:
            if asked is not None and e.kind in _HELP_END:
                if e.tick - asked > bound:
                    found.append((asked + bound, f"{creature} waited {e.tick - asked} ticks for help"))
                asked = None
            if e.kind == "help_requested":
                asked = e.tick
        if asked is not None and last - asked > bound:
            found.append((asked + bound, f"{creature} still waiting for help at tick {last} (asked at {asked})"))
    return _verdict("help_wait", "liveness", found)


def _task_ends(summary: RunSummary, ctx: RunContext, settle: int) -> Verdict:
    """Every task ends by itself (done, or failed with a reason) once faults are over and settle ticks passed."""
    found: list[tuple[int, str]] = []
    last = summary.ticks
    quiet = ctx.plan.last_fault_tick
    for w in task_windows(summary):
        t = w.task
        name = f"{t.creature} {t.kind} {t.target}"
        if t.status == "failed" and not t.reason:
            found.append((w.end, f"{name} failed without a reason"))
        elif t.status == "failed" and t.reason == "out_of_ticks":
            since = max(quiet, w.start)
            if last - since >= settle:
                found.append((since + settle, f"{name} still pending {last - since} ticks after the last fault"))
    return _verdict("task_ends", "liveness", found)


def check_run(summary: RunSummary, ctx: RunContext, bounds: Bounds | None = None) -> list[Verdict]:
    """Every checker's verdict on one run, safety first."""
    b = bounds or bounds_for(ctx)
    return [
        *_world_checks(summary),
        *_audit_checks(summary),
        _no_exception(summary),
        _asleep_acting(summary, ctx),
        _locate_answered(summary, ctx, b.locate),
        _help_wait(summary, b.help_wait),
        _task_ends(summary, ctx, b.settle),
    ]


def _audit_checks(summary: RunSummary) -> list[Verdict]:
    """The ground-truth checkers' results (coop_actors.audit), each a safety verdict of its own."""
    out = []
    for name, res in summary.checks.audit.items():
        if res.count == 0:
            out.append(Verdict(name, "safety", True))
        else:
            first = res.violations[0] if res.violations else None
            tick = first.tick if first is not None else None
            detail = first.detail if first is not None else ""
            ids = " ".join(str(m) for m in first.messages) if first is not None else ""
            out.append(Verdict(name, "safety", False, tick, detail + (f" [{ids}]" if ids else ""), res.count))
    return out


def failed_verdicts(verdicts: Iterable[Verdict]) -> list[Verdict]:
    """The verdicts that failed."""
    return [v for v in verdicts if not v.ok]
