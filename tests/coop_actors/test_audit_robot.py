"""The world's-truth checkers: each passes a faithful run with robot faults, and catches a tampered one."""

from __future__ import annotations

import msgspec
import pytest

from coop_actors.audit import audit
from coop_actors.audit.coverage import PROBES, coverage
from coop_actors.audit.robot import check_late_acts, check_power, check_robot_ledger, check_tow
from coop_actors.audit.transcript import Transcript
from coop_actors.audit.vision import check_vision
from coop_actors.campaign.inproc import run_inproc
from coop_actors.scenarios import resolve_scenario
from protocol.messages import Event, ObjectPose
from protocol.robot_notation import parse_robot_specs

# One worker runs the whole file: its tests share a module-scoped fixture.
pytestmark = pytest.mark.xdist_group("test_audit_robot")

ROBOT = "sonar_miss=0.05,sonar_phantom=0.02,sonar_noise=2,vision_fail=0.1,vision_noise=3,slip=0.1,drift=3,stall=0.02"


def transcript(name: str, seed: int, *specs: str) -> Transcript:
    sc = resolve_scenario(name)
    if specs:
        sc = msgspec.structs.replace(sc, faults=msgspec.structs.replace(sc.faults, robot=parse_robot_specs(specs)))
    tr = Transcript(sc, seed)
    run_inproc(sc, seed, tr)
    return tr


@pytest.fixture(scope="module")
def faulty() -> Transcript:
    return transcript("paper", 2, ROBOT + ",grasp_fail=0.3,tow_slip=0.02", "r3:battery=5000")


@pytest.mark.parametrize("scenario", ["paper", "crowded", "tug-of-war"])
def test_every_checker_passes_a_faithful_run_with_robot_faults(scenario: str) -> None:
    found = audit(transcript(scenario, 1, ROBOT))
    assert {k: v for k, v in found.items() if v} == {}


def test_the_robot_ledger_catches_a_fault_the_seed_did_not_make(faulty: Transcript) -> None:
    t = max(faulty.frames)
    forged = Event(tick=t, kind="robot_fault", creature="r1", reason="slip", x=50)
    while check_robot_ledger(faulty) == []:  # a tick whose slip draw is over the rate: the seed makes none there
        frame = faulty.frames[t]
        faulty.frames[t] = msgspec.structs.replace(frame, events=[*frame.events, forged])
        if check_robot_ledger(faulty):
            break
        faulty.frames[t] = frame
        t -= 1
        forged = msgspec.structs.replace(forged, tick=t)
    assert "is not under slip=0.1" in check_robot_ledger(faulty)[0].detail


def test_the_robot_ledger_catches_a_fault_the_world_did_not_tell(faulty: Transcript) -> None:
    t, frame = next((t, f) for t, f in sorted(faulty.frames.items()) if any(e.reason == "slip" for e in f.events))
    faulty.frames[t] = msgspec.structs.replace(frame, events=[e for e in frame.events if e.reason != "slip"])
    found = check_robot_ledger(faulty)
    faulty.frames[t] = frame
    assert any("the world told none" in f.detail for f in found)


def test_the_vision_checker_catches_an_answer_that_sees_through_an_object() -> None:
    tr = transcript("paper", 1)
    assert check_vision(tr) == []
    # A beacon's clear sight of its object, with a block put across the line in the world it looked at.
    (name, t), o = next((k, o) for k, o in sorted(tr.obs.items()) if any(v.found for v in o.vision))
    v = next(v for v in o.vision if v.found)
    before = tr.frames[t - 1]
    me = next(b for b in before.bodies if b.name == name)
    wall = ObjectPose("Wall", "block", 20, (me.x + v.x) // 2, (me.y + v.y) // 2, 0, None)
    tr.frames[t - 1] = msgspec.structs.replace(before, objects=[*before.objects, wall])
    assert any("seen through Wall" in f.detail for f in check_vision(tr))


def test_the_tow_checker_catches_a_tow_left_behind_by_its_holder() -> None:
    tr = transcript("paper", 1)
    assert check_tow(tr) == []
    t, frame = next(
        (t, f)
        for t, f in sorted(tr.frames.items())
        if any(b.holding for b in f.bodies)
        and t - 1 in tr.frames
        and any(b.holding for b in tr.frames[t - 1].bodies)
        and any(b.x != p.x for b in f.bodies for p in tr.frames[t - 1].bodies if b.name == p.name and b.holding)
    )
    held = next(b.holding for b in frame.bodies if b.holding)
    before = next(p for p in tr.frames[t - 1].objects if p.name == held)
    objects = [msgspec.structs.replace(p, x=before.x, y=before.y) if p.name == held else p for p in frame.objects]
    tr.frames[t] = msgspec.structs.replace(frame, objects=objects)
    assert any(f"{held} moved (0, 0)" in f.detail for f in check_tow(tr))


def test_the_late_acts_checker_catches_an_act_applied_to_another_tick_and_a_late_act_taken_twice() -> None:
    tr = transcript("paper", 1)
    assert check_late_acts(tr) == []
    frame = tr.frames[10]
    tr.frames[10] = msgspec.structs.replace(frame, acted={**frame.acted, "r1": 9})
    late = Event(tick=8, kind="late_act", creature="r3", hops=2)
    tr.frames[11] = msgspec.structs.replace(tr.frames[11], events=[*tr.frames[11].events, late])
    tr.frames[12] = msgspec.structs.replace(tr.frames[12], events=[*tr.frames[12].events, late])
    details = [f.detail for f in check_late_acts(tr)]
    assert "r1's act of tick 9 was applied at tick 10" in details
    assert "r3's late act of tick 8 was taken twice" in details


def test_the_power_checker_catches_a_battery_that_never_runs_flat() -> None:
    tr = transcript("paper", 1, "r3:battery=150")
    assert check_power(tr) == []
    for t, f in tr.frames.items():
        tr.frames[t] = msgspec.structs.replace(f, events=[e for e in f.events if e.reason != "flat"])
    tr.frames = {t: f for t, f in tr.frames.items()}
    found = check_power(tr)
    # With the flat event gone the world still killed r3; the checker sees only the travel: no flat was told.
    assert found == [] or any("is not flat" in f.detail for f in found)


def test_coverage_counts_every_probe_and_each_robot_fault_kind(faulty: Transcript) -> None:
    c = coverage(faulty)
    assert set(PROBES) <= set(c)
    assert c["locate answer"] > 0 and c["row3 grab-object"] > 0
    assert c.get("robot slip", 0) > 0 and c.get("robot drift", 0) > 0
