"""Tick phase marks: off unless asked for, and reduced to where a tick's time went."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from protocol.transport import PHASES_ENV, PhaseMarks, tick_breakdown


def test_marks_are_not_kept_without_the_environment_variable(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(PHASES_ENV, raising=False)
    marks = PhaseMarks("r1.1")
    marks.mark("rx", 1)
    marks.dump()
    assert marks.marks == [] and not marks.on


def test_marks_are_written_to_the_named_folder(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    monkeypatch.setenv(PHASES_ENV, str(tmp_path))
    marks = PhaseMarks("r1.1")
    marks.mark("rx", 7)
    marks.dump()
    [(phase, tick, _)] = json.loads((tmp_path / "r1.1.json").read_text())
    assert (phase, tick) == ("rx", 7)


def test_the_breakdown_subtracts_marks_across_processes(tmp_path: Path) -> None:
    # Tick t starts at 10t ms; published 1 ms later; creatures get it at +2 and +4 ms, act 0.5 ms later;
    # the world has both acts 1 ms after the last was sent and starts the next tick 1.5 ms after that.
    world, a, b = [], [], []
    for t in range(1, 11):
        s = t * 0.010
        world += [("start", t, s), ("published", t, s + 0.001), ("acted", t, s + 0.0055)]
        a += [("rx", t, s + 0.002), ("act", t, s + 0.0025)]
        b += [("rx", t, s + 0.004), ("act", t, s + 0.0045)]
    for name, marks in (("world", world), ("a.1", a), ("b.1", b)):
        (tmp_path / f"{name}.json").write_text(json.dumps(marks))
    parts = tick_breakdown(tmp_path, skip=0)
    assert parts["ticks"] == 9  # the last tick has no next start
    assert parts["world_publish_us"] == pytest.approx(1000, abs=1)
    assert parts["to_first_creature_us"] == pytest.approx(1000, abs=1)
    assert parts["to_last_creature_us"] == pytest.approx(3000, abs=1)
    assert parts["creature_work_us"] == pytest.approx(500, abs=1)
    assert parts["last_act_to_world_us"] == pytest.approx(1000, abs=1)
    assert parts["world_step_us"] == pytest.approx(4500, abs=1)
    assert parts["period_us"] == pytest.approx(10000, abs=1)


def test_no_marks_give_no_breakdown(tmp_path: Path) -> None:
    assert tick_breakdown(tmp_path) == {}
