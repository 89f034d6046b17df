"""Planted bugs in real fleets: the ground-truth checkers read the fleet's trace and flag them, as in-process."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from fleet import coop

pytestmark = pytest.mark.integration

BENCH = Path(__file__).resolve().parents[2] / "benchmarks"


def _with_mutant(name: str, *args: str, tmp: Path) -> dict[str, object]:
    env = {**os.environ, "COOP_MUTANT": name, "PYTHONPATH": f"{BENCH / 'mutant_site'}:{BENCH}"}
    _code, doc, err = coop("run", *args, "--trace", str(tmp / f"{name}.mcap"), env=env)
    assert doc, err[-2000:]
    return doc


@pytest.mark.parametrize(
    ("mutant", "args", "checker"),
    [
        ("locate_answers_the_origin", ("paper", "--seed", "1"), "locate"),
        ("ring_blind_to_polygons", ("paper", "--seed", "1"), "sensing"),
        (
            "loop_keeps_one_copy",
            ("paper", "--seed", "1", "--loss", "0.3", "--latency", "1..3", "--dup", "0.2"),
            "rf_ledger",
        ),
        ("late_act_applied", ("paper", "--seed", "1", "--robot", "loop_stall=0.05", "--no-trace"), "late_acts"),
        ("battery_ignores_tow", ("paper", "--seed", "1", "--robot", "r2:battery=400", "--no-trace"), "power"),
    ],
)
def test_a_planted_bug_in_a_real_fleet_is_flagged_by_its_checker(
    mutant: str, args: tuple[str, ...], checker: str, tmp_path: Path
) -> None:
    doc = _with_mutant(mutant, *args, tmp=tmp_path)
    audit = doc["checks"]["audit"]  # type: ignore[index]
    assert audit[checker]["count"] > 0, audit


def test_the_same_fleet_without_a_mutant_flags_nothing(tmp_path: Path) -> None:
    code, doc, err = coop("run", "paper", "--seed", "1", "--trace", str(tmp_path / "clean.mcap"))
    assert code == 0, err[-2000:]
    assert {k: v["count"] for k, v in doc["checks"]["audit"].items() if v["count"]} == {}
