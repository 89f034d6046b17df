"""Exit codes carry the verdict: a planted bug that a checker flags exits 3 from every verb, and --json says so.

The bug is benchmarks/mutants.py's ``loop_keeps_one_copy`` (a receiver delivers a duplicated message
once): with --dup 0.2 the world's RF ledger and the ground-truth rf_ledger both flag it, while every
task still ends done, so 3 is the checkers' verdict and not a failed task's.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from fleet import coop

from coop_actors.cli import main

# One worker runs the whole file: its tests share a module's fleet (and may read what an earlier one left).
pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("test_exit_codes")]

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"
PLANTED = {"COOP_MUTANT": "loop_keeps_one_copy", "PYTHONPATH": f"{BENCH / 'mutant_site'}:{BENCH}"}
PAPER = ("paper", "--seed", "1", "--dup", "0.2")


def run_main(argv: list[str]) -> tuple[int, str]:
    """`coop ARGV` in this process; its exit code and stdout."""
    raw = io.BytesIO()
    out = io.TextIOWrapper(raw, encoding="utf-8")  # with a buffer: `coop trace --json` writes bytes
    with contextlib.redirect_stdout(out):
        code = main(argv)
    out.flush()
    return code, raw.getvalue().decode()


@pytest.fixture(scope="module")
def planted_run(tmp_path_factory: pytest.TempPathFactory) -> tuple[int, dict[str, Any], Path]:
    """`coop run` as a real fleet with the bug in every process: its exit code, --json document and trace."""
    trace = tmp_path_factory.mktemp("run") / "planted.mcap"
    code, doc, err = coop("run", *PAPER, "--trace", str(trace), env={**os.environ, **PLANTED})
    assert doc, err[-2000:]
    return code, doc, trace


@pytest.fixture(scope="module")
def planted_campaign(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[int, str, Path]]:
    """A one-run campaign on the in-process engine; its pool's processes start with the bug planted."""
    out = tmp_path_factory.mktemp("campaign")
    with pytest.MonkeyPatch.context() as mp:
        for name, value in PLANTED.items():
            mp.setenv(name, value)
        argv = ["faults", "paper", "--seeds", "1", "--dup", "0.2", "--engine", "inproc", "--workers", "1"]
        code, text = run_main([*argv, "--out", str(out), "--json"])
        yield code, text, out


def test_run_with_a_checker_violation_exits_3(planted_run: tuple[int, dict[str, Any], Path]) -> None:
    code, doc, _trace = planted_run
    assert [t["status"] for t in doc["tasks"]] == ["done", "done"]
    assert doc["checks"]["rf_delivery"]["count"] > 0 and doc["checks"]["audit"]["rf_ledger"]["count"] > 0
    assert (code, doc["exit_code"], doc["verdict"]) == (3, 3, "violations")


def test_trace_why_on_a_trace_with_checker_violations_exits_3(planted_run: tuple[int, dict[str, Any], Path]) -> None:
    _code, _doc, trace = planted_run
    code, text = run_main(["trace", "why", str(trace), "r1"])
    assert code == 3 and "violations in all (exit code 3)" in text, text[-1000:]
    code, text = run_main(["trace", "why", str(trace), "r1", "--json"])
    doc = json.loads(text)
    assert code == 3 and (doc["exit_code"], doc["verdict"]) == (3, "violations") and doc["violations_in_trace"] > 0


def test_a_campaign_with_a_bug_run_exits_3(planted_campaign: tuple[int, str, Path]) -> None:
    code, text, out = planted_campaign
    [record] = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    assert record["run_class"] == "bug" and "rf_delivery" in record["failed_checkers"]
    [setting] = [json.loads(line) for line in text.splitlines() if line.startswith("{")]
    assert code == 3 and (setting["exit_code"], setting["verdict"]) == (3, "violations")


def test_faults_replay_of_a_run_with_checker_violations_exits_3(planted_campaign: tuple[int, str, Path]) -> None:
    _code, _text, out = planted_campaign
    with pytest.MonkeyPatch.context() as mp:
        for name, value in PLANTED.items():
            mp.setenv(name, value)  # the replay's fleet (a real `coop run`) inherits the planted bug
        code, text = run_main(["faults", "replay", str(out), "0", "--json"])
    doc = json.loads(text)
    assert doc["match"] and "rf_delivery" in doc["violations"]
    assert code == 3 and (doc["exit_code"], doc["verdict"]) == (3, "violations")
