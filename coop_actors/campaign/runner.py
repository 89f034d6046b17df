"""Runs a campaign: each run a real fleet (``coop run ... --json`` in its own process), N at a time.

Every run gets its own run id and router port from the launcher. A finished run is appended to
results.jsonl and synced before the next one is taken; on SIGINT/SIGTERM the runs in flight are
interrupted and dropped (never half-recorded), and if the campaign itself is SIGKILLed each run is
sent SIGTERM by the kernel (PR_SET_PDEATHSIG), so no fleet outlives it.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import json
import os
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from coop_actors.campaign.context import RunContext, context_of
from coop_actors.campaign.records import append_record, load_records, make_record, repair_tail, results_path
from coop_actors.campaign.settings import Plan, RunSpec, Setting, coop_run_argv, fault_plan, python_coop
from coop_actors.forkserver import die_with_parent
from coop_actors.spawners import SpawnMode
from protocol.errors import ScenarioError
from protocol.scenario import Scenario

__all__ = [
    "CampaignResult",
    "RunResult",
    "default_workers",
    "error_summary",
    "run_campaign",
    "run_fleet",
    "run_timeout_for",
]

STOP_WAIT_S = 15.0  # how long an interrupted run may take to stop its fleet before it is SIGKILLed


def default_workers() -> int:
    """Fleets in parallel by default: one per core this process may use."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    return max(1, cores)


def run_timeout_for(max_ticks: int) -> float:
    """A wall-clock ceiling for one run: startup plus a slow tick rate (a hung fleet is a finding, not a stall)."""
    return 90.0 + max_ticks * 0.1


def _die_with_parent() -> None:
    # Runs in the child between fork and exec: the kernel sends SIGTERM when the campaign dies, even by SIGKILL.
    die_with_parent(signal.SIGTERM)


@dataclass(slots=True)
class RunResult:
    """What one ``coop run`` subprocess gave back."""

    exit_code: int | None
    summary: dict[str, Any] | None
    stderr: str
    wall_s: float
    timed_out: bool = False
    interrupted: bool = False


def _last_json(out: bytes) -> dict[str, Any] | None:
    for line in reversed(out.decode(errors="replace").splitlines()):
        if line.startswith("{"):
            try:
                doc = json.loads(line)
            except ValueError:
                return None
            return doc if isinstance(doc, dict) else None
    return None


def _signal(proc: asyncio.subprocess.Process, sig: int) -> None:
    if proc.returncode is None:
        with contextlib.suppress(ProcessLookupError):
            proc.send_signal(sig)


async def run_fleet(
    argv: list[str], timeout_s: float, stop: asyncio.Event | None = None, spawn: SpawnMode = "fork"
) -> RunResult:
    """Run ``coop run ARGV --json`` to its end (or until stop is set or timeout_s passes)."""
    t0 = time.monotonic()
    proc = await asyncio.create_subprocess_exec(
        *python_coop(),
        "run",
        *argv,
        "--json",
        "--spawn",
        spawn,
        stdin=asyncio.subprocess.DEVNULL,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
        start_new_session=True,  # a Ctrl-C reaches the campaign only, which stops its runs in order
        preexec_fn=_die_with_parent,
    )
    comm = asyncio.ensure_future(proc.communicate())
    waits: set[asyncio.Future[Any]] = {comm}
    stopper = asyncio.ensure_future(stop.wait()) if stop is not None else None
    if stopper is not None:
        waits.add(stopper)
    done, _ = await asyncio.wait(waits, timeout=timeout_s, return_when=asyncio.FIRST_COMPLETED)
    interrupted = timed_out = False
    if comm not in done:
        interrupted = stop is not None and stop.is_set()
        timed_out = not interrupted
        _signal(proc, signal.SIGINT)  # the launcher stops its fleet by pid on SIGINT
        try:
            await asyncio.wait_for(asyncio.shield(comm), STOP_WAIT_S)
        except TimeoutError:
            _signal(proc, signal.SIGKILL)
            await comm
    if stopper is not None:
        stopper.cancel()
    out, err = comm.result()
    summary = _last_json(out)
    if summary is not None and summary.get("outcome") == "interrupted" and not timed_out:
        interrupted = True
    return RunResult(
        proc.returncode, summary, err.decode(errors="replace")[-2000:], time.monotonic() - t0, timed_out, interrupted
    )


@dataclass(slots=True)
class CampaignResult:
    """How a campaign (or one resumption of it) went."""

    planned: int
    skipped: int
    ran: int = 0
    failed: int = 0
    interrupted: bool = False
    records: list[dict[str, Any]] = field(default_factory=list)  # this campaign's records, in plan order


Progress = Callable[[dict[str, Any]], None]


def error_summary(res: RunResult, spec: RunSpec) -> dict[str, Any]:
    """The summary recorded for a run that gave none (it crashed or timed out)."""
    return {
        "seed": spec.seed,
        "outcome": "harness_timeout" if res.timed_out else "error",
        "ticks": 0,
        "tasks": [],
        "counters": {},
        "events": [],
        "trace_digest": "",
    }


async def run_campaign(
    plan: Plan,
    sc: Scenario,
    out_dir: Path,
    workers: int,
    resume: bool = False,
    trace: bool = False,
    run_timeout_s: float | None = None,
    on_start: Callable[[int, int], None] | None = None,
    on_record: Progress | None = None,
    spawn: SpawnMode = "fork",
) -> CampaignResult:
    """Run every run of the plan not yet in out_dir/results.jsonl, `workers` fleets at a time."""
    out_dir.mkdir(parents=True, exist_ok=True)
    with _lock(out_dir):
        path = results_path(out_dir)
        repair_tail(path)
        existing = load_records(path)
        if existing and not resume:
            raise ScenarioError(
                f"--out {out_dir}: results.jsonl already has {len(existing)} runs; add --resume or pick a new --out"
            )
        (out_dir / "campaign.json").write_text(json.dumps(_describe(plan), indent=1) + "\n")
        done = {r["key"] for r in existing}
        todo = [r for r in plan.runs if r.key not in done]
        result = CampaignResult(planned=len(plan.runs), skipped=len(plan.runs) - len(todo))
        if on_start is not None:
            on_start(len(plan.runs), result.skipped)
        contexts: dict[Setting, RunContext] = {
            s: context_of(sc, fault_plan(sc.faults, s), plan.max_ticks) for s in plan.settings
        }
        timeout = run_timeout_s or run_timeout_for(plan.max_ticks or sc.max_ticks)
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        queue = list(reversed(todo))
        lines = len(existing)
        traces = out_dir / "traces"

        async def worker() -> None:
            nonlocal lines
            while queue and not stop.is_set():
                spec = queue.pop()
                mcap = None
                if trace:
                    traces.mkdir(exist_ok=True)
                    mcap = str(traces / f"{spec.key}.mcap")
                argv = coop_run_argv(plan.scenario, spec.setting, spec.seed, plan.max_ticks, mcap, sc.faults)
                res = await run_fleet(argv, timeout, stop, spawn)
                if res.interrupted:
                    continue  # not finished: a resumption runs it again
                summary = res.summary or error_summary(res, spec)
                error = "" if res.summary else (res.stderr or f"coop run exited {res.exit_code} without a summary")
                rec = make_record(
                    spec,
                    plan.scenario,
                    plan.max_ticks,
                    summary,
                    contexts[spec.setting],
                    lines,
                    res.exit_code,
                    res.wall_s,
                    error,
                )
                append_record(path, rec)
                lines += 1
                result.ran += 1
                result.failed += int(not rec["ok"])
                if on_record is not None:
                    on_record(rec)

        try:
            await asyncio.gather(*(worker() for _ in range(max(1, min(workers, len(todo) or 1)))))
        finally:
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
        result.interrupted = stop.is_set() and bool(queue or result.ran + result.skipped < result.planned)
        keys = {r.key: r.index for r in plan.runs}
        mine = [r for r in load_records(path) if r["key"] in keys]
        result.records = sorted({r["key"]: r for r in mine}.values(), key=lambda r: keys[r["key"]])
        return result


def _lock(out_dir: Path) -> IO[bytes]:
    """Hold DIR/campaign.lock for the campaign's life: two campaigns appending to one file would duplicate runs."""
    f = open(out_dir / "campaign.lock", "wb")  # noqa: SIM115 (held open until the campaign ends)
    try:
        fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        f.close()
        raise ScenarioError(f"--out {out_dir}: another campaign is running there") from None
    return f


def _describe(plan: Plan) -> dict[str, Any]:
    return {
        "scenario": plan.scenario,
        "scenario_name": plan.scenario_name,
        "scenario_digest": plan.scenario_digest,
        "seeds": plan.seeds,
        "max_ticks": plan.max_ticks,
        "settings": [s.to_json() for s in plan.settings],
        "runs": len(plan.runs),
    }
