"""The paper's creatures tell its story in real processes over real Zenoh."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest
from fleet import COOP, background_run, coop, registered_run, wait_for

from coop_actors.audit.from_trace import transcript_of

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
    if scenario == "same-target":
        # The second creature chases and tracks the object until the first releases it: r1's locates while
        # r2 tows Cylinder1 find it somewhere new each time, and r1 grasps it only after r2 let it go.
        ev = doc["events"]
        towed = (ev[first(ev, kind="grasped", creature="r2")]["tick"], ev[indices[0]]["tick"])
        seen = {(e["x"], e["y"]) for e in ev if e["kind"] == "located" and e["creature"] == "r1"}
        tracked = {
            (e["x"], e["y"])
            for e in ev
            if e["kind"] == "located" and e["creature"] == "r1" and towed[0] < e["tick"] < towed[1]
        }
        assert len(tracked) >= 3 and len(seen) >= 4
        assert ev[indices[1]]["tick"] > towed[1]


def test_the_tug_of_war_holds_one_object_between_two_pullers_until_the_operator_moves_it(tmp_path: Path) -> None:
    trace = tmp_path / "tug.mcap"
    code, doc, err = coop("run", "tug-of-war", "--seed", "1", "--trace", str(trace))
    assert code == 0, err
    tr = transcript_of(trace)
    tug = [
        t
        for t, f in sorted(tr.frames.items())
        if sorted(b.name for b in f.bodies if b.holding == "Cylinder1") == ["r1", "r2"]
    ]
    assert len(tug) >= 200 and tug[-1] < 300  # both hold it until the operator's tick
    at = {t: next(o for o in tr.frames[t].objects if o.name == "Cylinder1") for t in (tug[0], tug[-1])}
    assert abs(at[tug[-1]].x - at[tug[0]].x) + abs(at[tug[-1]].y - at[tug[0]].y) <= 10  # neither gains ground
    moved = first(doc["events"], kind="intervention", object="Cylinder1")
    assert doc["events"][moved]["tick"] == 300
    assert [(t["creature"], t["status"]) for t in doc["tasks"]] == [("r1", "done"), ("r2", "done")]
    assert doc["checks"]["safety"]["violations"] == []  # several holders are no violation under the paper's rule


BEACON_DROP = """
name = "beacon-drop"
radius = 300
max_ticks = 40

[[creatures]]
name = "b1"
kind = "beacon"
x = 0
y = 0
radius = 6
vision_range = 700

[[creatures]]
name = "r1"
kind = "retriever"
x = -200
y = 0

[[commands]]
tick = 5
cmd = "add-obstacle"
object = "Dropped"
shape = "cylinder"
size = 8
x = 16
y = 0
"""


def test_an_object_dropped_next_to_a_beacon_makes_it_move_a_safe_distance_away(tmp_path: Path) -> None:
    scenario, trace = tmp_path / "drop.toml", tmp_path / "drop.mcap"
    scenario.write_text(BEACON_DROP)
    code, _, err = coop("run", str(scenario), "--trace", str(trace))
    assert code == 0, err
    tr = transcript_of(trace)
    where = {t: next((b.x, b.y) for b in f.bodies if b.name == "b1") for t, f in tr.frames.items()}
    assert all(where[t] == (0, 0) for t in range(1, 5))  # a beacon with nothing near stands still
    assert where[max(where)][0] < 0  # it backed away from the object dropped east of it ...
    gap = 16 - 8 - 6 - where[max(where)][0]  # ... until the object's rim is out of its ring's range (6)
    assert gap >= 6 and tr.obs[("b1", max(where))].proximity is None
    assert {tr.frames[t].plans.get("b1") for t in range(5, 8)} == {"runaway"}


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
        assert unknown.returncode == 2 and "r9" in unknown.stderr and not unknown.stdout
        missing = _operator("cmd", *run, "retrieve", "r3", "Cylinder99")
        assert missing.returncode == 2 and "Cylinder99" in missing.stderr
        outside = _operator("world", *run, "move-object", "Cylinder3", "900", "0")
        assert outside.returncode == 2 and "outside the work area" in outside.stderr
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
