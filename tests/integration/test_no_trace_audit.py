"""Runs without a trace are audited all the same: the checkers read a record kept in the work folder, then deleted."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path
from typing import Any

import pytest
from fleet import COOP

from coop_actors.audit import CHECKERS

pytestmark = pytest.mark.integration

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
MUTANT = "locate_answers_the_origin"  # flagged by locate in a real fleet of the paper scenario, seed 1


def _coop(*args: str, cwd: Path, mutant: str | None = None) -> subprocess.CompletedProcess[str]:
    env = dict(os.environ)
    if mutant is not None:
        env |= {"COOP_MUTANT": mutant, "PYTHONPATH": f"{BENCH / 'mutant_site'}:{BENCH}"}
    return subprocess.run([*COOP, *args], capture_output=True, text=True, timeout=240, env=env, cwd=cwd)


def _run(*args: str, cwd: Path, mutant: str | None = None) -> dict[str, Any]:
    proc = _coop("run", "paper", "--seed", "1", *args, "--json", cwd=cwd, mutant=mutant)
    assert proc.stdout.strip(), proc.stderr[-2000:]
    doc: dict[str, Any] = json.loads(proc.stdout.strip().splitlines()[-1])
    return doc


def _flagged(doc: dict[str, Any]) -> set[str]:
    return {name for name, res in doc["checks"]["audit"].items() if res["count"]}


def test_a_fleet_run_without_a_trace_has_every_ground_truth_checker_and_leaves_no_trace_file(tmp_path: Path) -> None:
    work = tmp_path / "work"
    doc = _run("--no-trace", "--workdir", str(work), cwd=tmp_path)
    assert doc["outcome"] == "done" and doc["trace"] is None
    assert set(doc["checks"]["audit"]) == {c.name for c in CHECKERS}
    assert _flagged(doc) == set()
    assert (work / "recorder.log").exists()  # it was recorded, into the work folder it was told to keep
    assert sorted(p.name for p in tmp_path.rglob("*.mcap")) == [] and not (tmp_path / "traces").exists()


def test_a_planted_bug_in_a_run_without_a_trace_is_flagged_by_the_checkers_of_a_traced_one(tmp_path: Path) -> None:
    quiet = _run("--no-trace", cwd=tmp_path, mutant=MUTANT)
    traced = _run("--trace", str(tmp_path / "traced.mcap"), cwd=tmp_path, mutant=MUTANT)
    assert quiet["trace_digest"] == traced["trace_digest"]
    assert "locate" in _flagged(traced) and _flagged(quiet) == _flagged(traced)
    assert [p.name for p in tmp_path.rglob("*.mcap")] == ["traced.mcap"]


def test_a_campaign_without_traces_gives_every_run_each_checkers_verdict_and_flags_a_planted_bug(
    tmp_path: Path,
) -> None:
    out = tmp_path / "campaign"
    proc = _coop("faults", "paper", "--seeds", "1", "--no-trace", "--out", str(out), cwd=tmp_path, mutant=MUTANT)
    [rec] = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert {c.name for c in CHECKERS} <= {v["checker"] for v in rec["verdicts"]}
    assert "locate" in rec["failed_checkers"], (rec["failed_checkers"], proc.stderr[-2000:])
    assert sorted(p.name for p in tmp_path.rglob("*.mcap")) == [] and not (out / "traces").exists()
