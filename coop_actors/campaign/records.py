"""results.jsonl: one JSON line per finished run, appended and synced as each run ends, so nothing finished is lost."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from coop_actors.campaign.checks import check_run, failed_verdicts
from coop_actors.campaign.classify import failures
from coop_actors.campaign.context import RunContext
from coop_actors.campaign.settings import RunSpec
from protocol.errors import CoopError

__all__ = [
    "COUNTERS",
    "append_record",
    "find_record",
    "load_records",
    "make_record",
    "repair_tail",
    "results_path",
]

COUNTERS = (
    "rf_sent",
    "rf_delivered",
    "rf_dropped",
    "rf_duplicated",
    "rf_missing",
    "rf_late",
    "missed_ticks",
    "ops_overruns",
    "state_overruns",
    "rf_overruns",
    "rejected",
)


def results_path(out_dir: str | Path) -> Path:
    """Where a campaign's run records live."""
    return Path(out_dir) / "results.jsonl"


def load_records(path: Path) -> list[dict[str, Any]]:
    """Every complete record in the file; a line torn by a kill mid-write is skipped."""
    if not path.exists():
        return []
    out: list[dict[str, Any]] = []
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            rec = json.loads(line)
        except ValueError:
            continue
        if isinstance(rec, dict) and "key" in rec:
            out.append(rec)
    return out


def repair_tail(path: Path) -> None:
    """Cut a torn last line (no newline: the writer was killed mid-line) so the next append starts clean."""
    if not path.exists():
        return
    data = path.read_bytes()
    if data and not data.endswith(b"\n"):
        with open(path, "r+b") as f:
            f.truncate(data.rfind(b"\n") + 1)


def append_record(path: Path, record: dict[str, Any]) -> None:
    """Append one record as one line and sync it to disk before returning."""
    line = json.dumps(record, separators=(",", ":")) + "\n"
    with open(path, "a", encoding="utf-8") as f:
        f.write(line)
        f.flush()
        os.fsync(f.fileno())


def find_record(records: list[dict[str, Any]], run: str) -> dict[str, Any]:
    """A record by its key, or by its index (0-based line of results.jsonl)."""
    for r in records:
        if r.get("key") == run:
            return r
    if run.isdigit() and int(run) < len(records):
        return records[int(run)]
    raise CoopError(f"no run {run!r}: give a run key or an index 0..{len(records) - 1}")


def _summed(counters: dict[str, dict[str, Any]]) -> dict[str, int]:
    return {k: sum(int(c.get(k, 0)) for c in counters.values()) for k in COUNTERS}


def make_record(
    spec: RunSpec,
    scenario: str,
    max_ticks: int | None,
    summary: dict[str, Any],
    ctx: RunContext,
    index: int,
    exit_code: int | None = None,
    wall_s: float = 0.0,
    error: str = "",
) -> dict[str, Any]:
    """The results.jsonl line for one finished run."""
    verdicts = check_run(summary, ctx) if summary.get("events") is not None else []
    bad = failed_verdicts(verdicts)
    fails = failures(summary, ctx)
    events = summary.get("events", [])
    outcome = str(summary.get("outcome", "error"))
    # A run without tasks (a swarm) ends at its tick limit: that is success when no checker failed.
    ok = outcome in ("done", "max_ticks") and not fails and not bad
    rec: dict[str, Any] = {
        "key": spec.key,
        "index": index,
        "plan_index": spec.index,
        "scenario": scenario,
        "setting": spec.setting.label,
        "settings": spec.setting.to_json(),
        "seed": spec.seed,
        "max_ticks": max_ticks,
        "run_id": summary.get("run_id", ""),
        "outcome": outcome,
        "ok": ok,
        "ticks": int(summary.get("ticks", 0)),
        "tasks": summary.get("tasks", []),
        "failures": fails,
        "failed_checkers": [v.checker for v in bad],
        "verdicts": [v.to_json() for v in verdicts],
        "counters": _summed(summary.get("counters", {})),
        "help_requests": sum(1 for e in events if e["kind"] == "help_requested"),
        "locate_hops": [int(e["hops"]) for e in events if e["kind"] == "located" and e.get("hops") is not None],
        "trace_digest": summary.get("trace_digest", ""),
        "reproduce": summary.get("reproduce", ""),
        "exit_code": exit_code,
        "wall_s": round(wall_s, 2),
        "timing": {
            k: v for k, v in (summary.get("timing") or {}).items() if k in ("startup_s", "run_s", "ticks_per_s")
        },
    }
    if summary.get("trace"):
        rec["trace"] = summary["trace"]
    if error:
        rec["error"] = error
    return rec
