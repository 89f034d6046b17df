"""The paper's creatures tell its story in real processes over real Zenoh."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest
from fleet import COOP, background_run, coop, registered_run, wait_for

pytestmark = pytest.mark.integration

SCENARIOS = Path(__file__).parents[2] / "coop_actors" / "scenarios"


def first(events: list[dict[str, Any]], **match: Any) -> int:
    """Index of the first event with all the given fields, or fail naming it."""
    for i, e in enumerate(events):
        if all(e.get(k) == v for k, v in match.items()):
            return i
    raise AssertionError(f"no event {match} in {[(e['tick'], e['creature'], e['kind']) for e in events]}")


def no_object_held_twice(doc: dict[str, Any]) -> None:
    safety = doc["checks"]["safety"]
    assert [v for v in safety["violations"] if v["checker"] == "one_holder"] == []


def test_the_paper_story_happens_in_order() -> None:
    code, doc, err = coop("run", "paper", "--seed", "1", "--no-trace")
    assert code == 0, err
    ev = doc["events"]
    stuck = first(ev, kind="stuck", creature="r3")
    assert ev[stuck]["object"] in ("Triangle4", "Block2")
    claimed = first(ev, kind="help_claimed", creature="r2")
    r2_grasp = first(ev, kind="grasped", creature="r2")
    r3_grasp = first(ev, kind="grasped", creature="r3", object="Cylinder1")
    assert stuck < claimed < r2_grasp < r3_grasp
    assert ev[r2_grasp]["object"] == ev[stuck]["object"]
    first(ev, kind="task_done", creature="r3", object="Cylinder1")
    first(ev, kind="task_done", creature="r1")
    first(ev, kind="arrived", creature="r1")
    first(ev, kind="encounter", creature="r1", other="r3")
    assert [t["status"] for t in doc["tasks"]] == ["done", "done"]
    no_object_held_twice(doc)


def test_the_paper_story_survives_loss_and_latency_and_shows_what_was_lost() -> None:
    code, doc, err = coop("run", "paper", "--seed", "1", "--loss", "0.2", "--latency", "1..3", "--no-trace")
    assert code == 0, err
    assert sum(c["rf_dropped"] for c in doc["counters"].values()) > 0
    assert doc["checks"]["rf_delivery"]["violations"] == []
    no_object_held_twice(doc)


@pytest.mark.parametrize(
    ("scenario", "telling"),
    [
        ("moved-target", [{"kind": "intervention", "object": "Cylinder3"}, {"kind": "task_done", "creature": "r2"}]),
        ("blocked-path", [{"kind": "intervention", "object": "Block9"}, {"kind": "task_done", "creature": "r3"}]),
        (
            "same-target",
            [{"kind": "task_done", "creature": "r2"}, {"kind": "grasped", "creature": "r1", "object": "Cylinder1"}],
        ),
    ],
)
def test_each_built_in_scenario_succeeds_with_its_own_telling_events(
    scenario: str, telling: list[dict[str, Any]]
) -> None:
    code, doc, err = coop("run", scenario, "--seed", "1", "--no-trace")
    assert code == 0, err
    indices = [first(doc["events"], **t) for t in telling]
    assert indices == sorted(indices)
    no_object_held_twice(doc)


def _operator(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COOP, *args], capture_output=True, text=True, timeout=60)


def test_operator_commands_reach_a_live_fleet_and_bad_ones_get_a_clear_error(tmp_path: Path) -> None:
    text = (SCENARIOS / "paper.toml").read_text()
    scenario = tmp_path / "idle.toml"
    scenario.write_text(text[: text.index("[[commands]]")].replace("max_ticks = 3000", "max_ticks = 100000"))
    with background_run(str(scenario), "--no-trace", workdir=tmp_path / "run") as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")
        run = ["--run", info["run_id"]]
        asleep = _operator("cmd", *run, "sleep", "r1")
        assert asleep.returncode == 0 and asleep.stdout.startswith("ok"), asleep.stdout + asleep.stderr
        ignored = _operator("cmd", *run, "move", "r1", "0", "-200")
        assert ignored.returncode == 0, ignored.stdout
        unknown = _operator("cmd", *run, "retrieve", "r9", "Cylinder1")
        assert unknown.returncode == 1 and "r9" in unknown.stdout
        missing = _operator("cmd", *run, "retrieve", "r3", "Cylinder99")
        assert missing.returncode == 1 and "Cylinder99" in missing.stdout
        outside = _operator("world", *run, "move-object", "Cylinder3", "900", "0")
        assert outside.returncode == 1 and "outside the work area" in outside.stdout
        moved = _operator("world", *run, "move-object", "Cylinder3", "250", "-200")
        assert moved.returncode == 0, moved.stdout
        go = _operator("cmd", *run, "retrieve", "r3", "Cylinder1")
        assert go.returncode == 0, go.stdout
        out, _ = proc.communicate(timeout=120)

    doc = json.loads(out.strip().splitlines()[-1])
    ev = doc["events"]
    first(ev, kind="command_ignored", creature="r1", reason="asleep")
    first(ev, kind="intervention", object="Cylinder3")
    first(ev, kind="task_done", creature="r3", object="Cylinder1")
    assert [t["creature"] for t in doc["tasks"]] == ["r3"]
