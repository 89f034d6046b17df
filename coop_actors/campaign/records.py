"""results.jsonl: one JSON line per finished run, appended and synced as each run ends, so nothing finished is lost."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import msgspec
from msgspec import Struct

from coop_actors.campaign.checks import Verdict, check_run, failed_verdicts
from coop_actors.campaign.classify import TaskFailure, failures
from coop_actors.campaign.context import RunContext, task_windows
from coop_actors.campaign.fairness import RunClass, classify_run
from coop_actors.campaign.settings import RunSpec, Setting
from protocol.errors import CoopError
from protocol.messages import TaskResult
from protocol.summary import Outcome, RunSummary, Timing

__all__ = [
    "COUNTERS",
    "CounterTotals",
    "RecordOutcome",
    "Results",
    "RunRecord",
    "append_record",
    "find_record",
    "load_records",
    "make_record",
    "read_results",
    "repair_tail",
    "results_path",
]

# How a recorded run ended: as its summary says, or the campaign stopped it after its wall-clock limit.
RecordOutcome = Literal[Outcome, "harness_timeout"]


class CounterTotals(Struct, frozen=True):
    """Every creature's counters of one run, summed."""

    rf_sent: int = 0
    rf_delivered: int = 0
    rf_dropped: int = 0
    rf_duplicated: int = 0
    rf_missing: int = 0
    rf_late: int = 0
    missed_ticks: int = 0
    ops_overruns: int = 0
    state_overruns: int = 0
    rf_overruns: int = 0
    rejected: int = 0


COUNTERS: tuple[str, ...] = CounterTotals.__struct_fields__


class RunRecord(Struct, frozen=True, kw_only=True, omit_defaults=True):
    """One line of results.jsonl: a finished run, checked and classified (trace, error: only when there is one)."""

    key: str
    index: int
    plan_index: int
    scenario: str
    setting: str  # the setting's label
    settings: Setting
    seed: int
    max_ticks: int | None
    run_id: str
    outcome: RecordOutcome
    ok: bool
    ticks: int
    tasks: list[TaskResult]
    failures: list[TaskFailure]
    failed_checkers: list[str]
    verdicts: list[Verdict]
    counters: CounterTotals
    help_requests: int
    locate_hops: list[int]
    trace_digest: str
    reproduce: str
    exit_code: int | None
    wall_s: float
    timing: Timing = Timing()
    trace: str | None = None
    error: str = ""
    run_class: RunClass = "ok"  # ok, bug or fault-explained (coop_actors.campaign.fairness states the rule)
    why: str = ""  # what made it a bug, or what explains it
    reproducible: bool = True  # False when a creature acted on a tick with messages missing (a wall-clock fallback)
    coverage: dict[str, int] = {}  # what the run walked (coop_actors.audit.coverage)


def results_path(out_dir: str | Path) -> Path:
    """Where a campaign's run records live."""
    return Path(out_dir) / "results.jsonl"


@dataclass(frozen=True, slots=True)
class Results:
    """What a results file holds: its records, and how many lines were none (torn by a kill, or not a record)."""

    records: list[RunRecord]
    unreadable: int = 0


_DECODER = msgspec.json.Decoder(RunRecord)
_ENCODER = msgspec.json.Encoder()


def read_results(path: Path) -> Results:
    """Every complete record in the file; a line torn by a kill mid-write, or not a record, is skipped and counted."""
    if not path.exists():
        return Results([])
    records: list[RunRecord] = []
    unreadable = 0
    for line in path.read_bytes().splitlines():
        if not line.strip():
            continue
        try:
            records.append(_DECODER.decode(line))
        except msgspec.DecodeError:
            unreadable += 1
    return Results(records, unreadable)


def load_records(path: Path) -> list[RunRecord]:
    """Every complete record in the file (see read_results)."""
    return read_results(path).records


def repair_tail(path: Path) -> None:
    """Cut a torn last line (no newline: the writer was killed mid-line) so the next append starts clean."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def append_record(path: Path, record: RunRecord) -> None:
    """Append one record as one line and sync it to disk before returning."""
    line = _ENCODER.encode(record) + b"\n"
    with open(path, "ab") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def find_record(records: list[RunRecord], run: str) -> RunRecord:
    """A record by its key, or by its index (0-based line of results.jsonl)."""
    for r in records:
        if r.key == run:
            return r
    if run.isdigit() and int(run) < len(records):
        return records[int(run)]
    raise CoopError(f"no run {run!r}: give a run key or an index 0..{len(records) - 1}")


def _summed(summary: RunSummary) -> CounterTotals:
    tallies = summary.counters.values()
    return CounterTotals(**{k: sum(getattr(c, k) for c in tallies) for k in COUNTERS})


def make_record(
    spec: RunSpec,
    scenario: str,
    max_ticks: int | None,
    summary: RunSummary | None,
    ctx: RunContext,
    index: int,
    exit_code: int | None = None,
    wall_s: float = 0.0,
    error: str = "",
    timed_out: bool = False,
) -> RunRecord:
    """The results.jsonl line for one finished run (summary None: it gave none, it crashed or timed out)."""
    if summary is None:
        summary = RunSummary(run_id="", seed=spec.seed)
        outcome: RecordOutcome = "harness_timeout" if timed_out else "error"
    else:
        outcome = summary.outcome
    verdicts = check_run(summary, ctx)
    bad = failed_verdicts(verdicts)
    fails = failures(summary, ctx)
    events = summary.events
    # A run without tasks (a swarm) ends at its tick limit: that is success when no checker failed.
    ok = outcome in ("done", "max_ticks") and not fails and not bad
    windows = {(w.creature, w.end): w for w in task_windows(summary)}
    flats = {e.creature: e.tick for e in events if e.kind == "robot_fault" and e.reason == "flat"}
    run_class, why = classify_run(ok, outcome, verdicts, fails, windows, ctx, flats)
    lockstep = summary.checks.audit.get("lockstep")
    return RunRecord(
        key=spec.key,
        index=index,
        plan_index=spec.index,
        scenario=scenario,
        setting=spec.setting.label,
        settings=spec.setting,
        seed=spec.seed,
        max_ticks=max_ticks,
        run_id=summary.run_id,
        outcome=outcome,
        ok=ok,
        ticks=summary.ticks,
        tasks=summary.tasks,
        failures=fails,
        failed_checkers=[v.checker for v in bad],
        verdicts=verdicts,
        counters=_summed(summary),
        help_requests=sum(1 for e in events if e.kind == "help_requested"),
        locate_hops=[e.hops for e in events if e.kind == "located" and e.hops is not None],
        trace_digest=summary.trace_digest,
        reproduce=summary.reproduce,
        exit_code=exit_code,
        wall_s=round(wall_s, 2),
        timing=summary.timing,
        trace=summary.trace or None,
        error=error,
        run_class=run_class,
        why=why,
        # The lockstep checker needs the trace; the creatures' own rf_missing counters say it without one.
        reproducible=(lockstep is None or lockstep.count == 0)
        and all(c.rf_missing == 0 for c in summary.counters.values()),
        coverage=summary.coverage,
    )
