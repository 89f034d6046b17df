"""What ``coop run`` prints of a run's summary, and the exit code its verdict gives."""

from __future__ import annotations

import shlex
import sys

import msgspec

from coop_actors.exits import VERDICTS, exit_code
from coop_actors.wording import count
from protocol.summary import RunSummary

__all__ = ["EVENTS_SHOWN", "judged", "print_summary", "summary_exit", "violations"]

_SAID = ("tick", "kind", "creature")  # every event line starts with these
EVENTS_SHOWN = 60  # the paper's whole story is about 30; a swarm's thousands would bury the verdict


def violations(summary: RunSummary) -> int:
    """How many violations the run's checkers reported: the world's safety and RF ledger, and the ground truth's."""
    checks = summary.checks
    return checks.safety.count + checks.rf_delivery.count + sum(r.count for r in checks.audit.values())


def summary_exit(summary: RunSummary) -> int:
    """The exit code of a run: 3 for any violation, 1 for a task not done or a run that did not end, else 0."""
    broke = summary.outcome in ("error", "interrupted", "startup_failed")
    failed = broke or not all(t.status == "done" for t in summary.tasks)
    return exit_code(failed=failed, violations=violations(summary) > 0)


def judged(summary: RunSummary) -> RunSummary:
    """The summary with its exit code and verdict filled in, as ``--json`` prints it."""
    code = summary_exit(summary)
    return msgspec.structs.replace(summary, exit_code=code, verdict=VERDICTS[code])


def _events(summary: RunSummary) -> list[str]:
    """The run's story, one line an event; what is left out is counted, with the command that shows it."""
    notable = [e for e in summary.events if e.kind not in ("encounter", "robot_fault", *_MAP_KINDS)]
    encounters = sum(1 for e in summary.events if e.kind == "encounter")
    maps: dict[str, int] = {}
    for e in summary.events:
        if e.kind in _MAP_KINDS:
            maps[e.kind] = maps.get(e.kind, 0) + 1
    robot: dict[str, int] = {}
    for e in summary.events:
        if e.kind == "robot_fault":
            robot[e.reason or ""] = robot.get(e.reason or "", 0) + 1
    shown = notable[:EVENTS_SHOWN]
    aside = "encounters and robot faults" if robot else "encounters"
    aside += ", space maps" if maps else ""
    lines = [f"  {count(len(notable), 'event')} ({aside} aside):"] if notable else []
    for e in shown:
        fields = msgspec.structs.asdict(e)
        extra = " ".join(f"{k}={v}" for k, v in fields.items() if k not in _SAID and v is not None)
        lines.append(f"    t={e.tick:<5} {e.creature:>8} {e.kind} {extra}")
    trace = shlex.quote(summary.trace) if summary.trace else None
    show = f"coop trace show {trace}" if trace else f"{summary.reproduce} --json"
    if len(notable) > len(shown):
        lines.append(f"    ... {count(len(notable) - len(shown), 'more event')} left out: {show}")
    if encounters:
        kind = " --kind encounter" if trace else ""
        lines.append(f"  {count(encounters, 'encounter')} left out: {show}{kind}")
    if robot:
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(robot.items()))
        lines.append(f"  {count(sum(robot.values()), 'robot fault')} ({kinds}) left out: {show}")
    if maps:
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(maps.items()))
        lines.append(f"  {count(sum(maps.values()), 'space map event')} ({kinds}) left out: {show}")
    return lines


# A map-guided run's maps change every few ticks: counted, not told line by line.
_MAP_KINDS = ("map_update", "map_forget", "path_planned")


def print_summary(summary: RunSummary) -> None:
    """The run in a few dozen lines: outcome, tasks, counters, events, checkers' verdict, digest, reproduction."""
    out = sys.stdout
    timing = summary.timing
    out.write(f"run {summary.run_id}  scenario {summary.scenario}  seed {summary.seed}\n")
    out.write(
        f"outcome {summary.outcome} after {count(summary.ticks, 'tick')} "
        f"({timing.ticks_per_s} ticks/s, first tick {timing.startup_s} s after launch)\n"
    )
    for t in summary.tasks:
        reason = f" ({t.reason})" if t.reason else ""
        out.write(f"  task {t.creature:>4} {t.kind:<8} {t.target:<12} {t.status}{reason} in {count(t.ticks, 'tick')}\n")
    for name, c in summary.counters.items():
        out.write(
            f"  {name:>4}: rf sent {c.rf_sent} delivered {c.rf_delivered} dropped {c.rf_dropped} "
            f"duplicated {c.rf_duplicated} overruns {c.ops_overruns + c.state_overruns + c.rf_overruns} "
            f"missed ticks {c.missed_ticks} rejected {c.rejected}"
            f" degraded {c.plan_degraded} trims {c.state_trims} inbox waited {c.inbox_deferred}\n"
        )
    for line in _events(summary):
        out.write(line + "\n")
    _checkers(summary)
    out.write(f"trace digest {summary.trace_digest}\n")
    if summary.trace:
        out.write(f"trace file {summary.trace}\n")
    if "--realtime" in summary.reproduce.split():
        # The seed does not decide a wall-clock run: which ticks each creature acted on, what it held when it
        # did and which acts reached the world in time were the machine's doing. Its trace records them.
        again = f"coop trace replay {summary.trace}" if summary.trace else "none: it was not traced (drop --no-trace)"
        out.write(f"reproduce: {again}  (a wall-clock run: its seed alone gives another run)\n")
        out.write(f"rerun the seed: {summary.reproduce}\n")
    else:
        out.write(f"reproduce: {summary.reproduce}\n")
    if summary.verdict:
        out.write(f"verdict: {summary.verdict} (exit code {summary.exit_code})\n")


def _checkers(summary: RunSummary) -> None:
    out = sys.stdout
    checks = summary.checks
    for name, r in (("safety", checks.safety), ("rf_delivery", checks.rf_delivery)):
        if r.count:
            first = r.violations[0] if r.violations else None
            where = f"; first at t={first.tick}: {first.detail}" if first is not None else ""
            out.write(f"world checker {name}: {count(r.count, 'violation')}{where}\n")
    if checks.rf_delivery.late_count:
        rf = checks.rf_delivery
        example = f"; first: {rf.late[0].detail}" if rf.late else ""
        late = count(rf.late_count, "RF copy", "RF copies")
        out.write(f"late on the wall clock: {late}, each the machine's doing{example}\n")
    audit = checks.audit
    if not audit:
        out.write("checkers: ground truth not run (no trace to read; see --no-trace)\n")
        return
    failed = {name: r for name, r in audit.items() if r.count}
    out.write(f"checkers: {len(audit) - len(failed)} of {len(audit)} ground-truth checkers found nothing\n")
    for name, r in failed.items():
        first = r.violations[0] if r.violations else None
        where = f"; first at t={first.tick}: {first.detail}" if first is not None else ""
        out.write(f"  {name}: {count(r.count, 'violation')}{where}\n")
