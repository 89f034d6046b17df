"""Robot faults as the world applies them: sensors, wheels, arm and battery, each decided by the seed."""

from __future__ import annotations

from typing import Any

import msgspec
from helpers.world import mk_body, world

from coop_actors.campaign.inproc import run_inproc
from coop_actors.scenarios import resolve_scenario
from protocol.messages import Act, ArmCommand, Observation, Ping, VisionResult
from protocol.robot import RobotFaults, RobotPlan, robot_draw
from protocol.robot_notation import parse_robot_specs
from protocol.scenario import Scenario
from world_service.physics import step
from world_service.robot import Power, act_faults, drain, motor_stalled, sense_faults
from world_service.state import Obj

ENV: dict[str, Any] = {"run": "t", "sender": "r1", "inc": 1, "seq": 1, "tick": 1}


def obs(**kw: Any) -> Observation:
    fields: dict[str, Any] = {"run": "t", "sender": "world", "inc": 0, "seq": 1, "tick": 1, "x": 0, "y": 0}
    return Observation(**(fields | {"heading": 0, "speed": 0, "to": "r1"} | kw))


def with_robot(name: str, *specs: str) -> Scenario:
    sc = resolve_scenario(name)
    return msgspec.structs.replace(sc, faults=msgspec.structs.replace(sc.faults, robot=parse_robot_specs(specs)))


def test_a_perfect_robot_gets_its_observation_and_act_unchanged() -> None:
    state = world([mk_body("r1", 0, 0)])
    o = obs(proximity=Ping(angle=10, distance=15))
    assert sense_faults(RobotPlan(), 1, state, 1, o) == (o, [])
    acts = {"r1": Act(**ENV, heading=90, speed=5)}
    assert act_faults(RobotPlan(), 1, state, acts, {"r1": 1}) == (acts, [])


def test_a_certain_sonar_miss_drops_the_reading_and_tells_it() -> None:
    state = world([mk_body("r1", 0, 0)])
    got, events = sense_faults(RobotPlan(sonar_miss=1.0), 1, state, 1, obs(proximity=Ping(angle=10, distance=15)))
    assert got.proximity is None
    assert [(e.kind, e.reason, e.x) for e in events] == [("robot_fault", "sonar_miss", 15)]


def test_a_certain_phantom_is_a_return_inside_the_ring_when_there_is_none() -> None:
    state = world([mk_body("r1", 0, 0)])
    got, events = sense_faults(RobotPlan(sonar_phantom=1.0), 3, state, 1, obs())
    assert got.proximity is not None and 10 <= got.proximity.distance <= 20
    assert [e.reason for e in events] == ["sonar_phantom"]


def test_a_failed_scan_answers_scan_failed_and_a_misread_locate_does_not_find_its_object() -> None:
    state = world(
        [mk_body("r1", 0, 0, vision_range=500)], [Obj("C1", "cylinder", 10, 100, 0), Obj("B1", "block", 10, 0, 90)]
    )
    seen = VisionResult(request="locate", found=True, object="C1", x=100, y=0)
    got, _ = sense_faults(RobotPlan(vision_fail=1.0), 1, state, 1, obs(vision=[seen]))
    assert got.vision[0].found is False and got.vision[0].reason == "scan_failed"
    got, _ = sense_faults(RobotPlan(vision_misread=1.0), 1, state, 1, obs(vision=[seen]))
    assert got.vision[0].found is False and got.vision[0].reason == "misrecognized"
    ident = VisionResult(request="identify", found=True, object="C1", x=100, y=0)
    got, _ = sense_faults(RobotPlan(vision_misread=1.0), 1, state, 1, obs(vision=[ident]))
    assert got.vision[0].object == "B1"  # another class, the nearest known


def test_a_ranging_bias_moves_the_answer_along_the_line_of_sight() -> None:
    state = world([mk_body("r1", 0, 0, vision_range=500)], [Obj("C1", "cylinder", 10, 100, 0)])
    seen = VisionResult(request="locate", found=True, object="C1", x=100, y=0)
    got, events = sense_faults(RobotPlan(vision_bias=0.1), 1, state, 1, obs(vision=[seen]))
    assert (got.vision[0].x, got.vision[0].y) == (110, 0)
    assert [e.reason for e in events] == ["vision_range"]


def test_a_slipping_wheel_covers_ten_to_ninety_percent_of_the_move() -> None:
    state = world([mk_body("r1", 0, 0)])
    acts, events = act_faults(RobotPlan(slip=1.0), 1, state, {"r1": Act(**ENV, heading=0, speed=10)}, {"r1": 1})
    assert 1 <= acts["r1"].speed <= 9
    assert events[0].reason == "slip" and 10 <= (events[0].x or 0) <= 90


def test_a_stall_holds_the_motors_for_its_ticks_and_then_lets_go() -> None:
    f = RobotFaults(stall=0.05, stall_ticks=4)
    start = next(t for t in range(1, 10_000) if robot_draw(1, "r1", 1, t, "stall") < f.stall)
    assert not motor_stalled(f, 1, "r1", 1, start - 1)  # the first draw under the rate starts the first stall
    assert all(motor_stalled(f, 1, "r1", 1, t) for t in range(start, start + 4))
    assert any(not motor_stalled(f, 1, "r1", 1, t) for t in range(start + 4, start + 40))


def test_a_failed_grasp_leaves_the_object_where_it_is() -> None:
    state = world([mk_body("r1", 0, 0, arm_extended=True)], [Obj("C1", "cylinder", 5, 20, 0)])
    grab = Act(**ENV, arm=ArmCommand(extend=True, direction=0, grasp="C1"))
    acts, events = act_faults(RobotPlan(grasp_fail=1.0), 1, state, {"r1": grab}, {"r1": 1})
    new, _ = step(state, acts)
    assert new.bodies[0].holding is None and [e.reason for e in events] == ["grasp_fail"]


def test_a_slipped_tow_is_let_go_where_it_is() -> None:
    state = world(
        [mk_body("r1", 0, 0, arm_extended=True, holding="C1")], [Obj("C1", "cylinder", 5, 20, 0, held_by="r1")]
    )
    tow = Act(**ENV, heading=180, speed=5, arm=ArmCommand(extend=True))
    acts, events = act_faults(RobotPlan(tow_slip=1.0), 1, state, {"r1": tow}, {"r1": 1})
    new, world_events = step(state, acts)
    assert new.bodies[0].holding is None and new.objects[0].held_by is None
    assert (new.objects[0].x, new.objects[0].y) == (20, 0)
    assert [e.reason for e in events] == ["tow_slip"] and [e.kind for e in world_events] == ["released"]


def test_a_battery_drains_with_travel_and_runs_flat_once() -> None:
    plan = RobotPlan(battery=12.0)
    before = world([mk_body("r1", 0, 0)])
    after = world([mk_body("r1", 10, 0)], tick=1)
    power = Power()
    assert drain(plan, before, after, [], power, {}) == []
    assert power.charge["r1"] == 2.0
    flat = drain(plan, after, world([mk_body("r1", 20, 0)], tick=2), [], power, {})
    assert [e.reason for e in flat] == ["flat"] and power.flat == {"r1"}
    assert drain(plan, after, world([mk_body("r1", 20, 0)], tick=3), [], power, {}) == []


def test_robot_faults_give_one_digest_per_seed_and_another_for_another_seed() -> None:
    sc = with_robot("paper", "sonar_miss=0.05,slip=0.2,drift=3,grasp_fail=0.2,vision_noise=3")
    a, b, c = run_inproc(sc, 4), run_inproc(sc, 4), run_inproc(sc, 5)
    assert a.trace_digest == b.trace_digest != c.trace_digest
    assert any(e.kind == "robot_fault" for e in a.events)


def test_a_run_without_robot_faults_tells_none() -> None:
    assert not [e for e in run_inproc(resolve_scenario("paper"), 1).events if e.kind == "robot_fault"]


def test_an_arm_that_always_fails_never_grasps_and_the_task_fails() -> None:
    s = run_inproc(msgspec.structs.replace(with_robot("same-target", "grasp_fail=1"), max_ticks=400), 1)
    assert not [e for e in s.events if e.kind == "grasped"]
    assert all(t.status != "done" for t in s.tasks if t.kind == "retrieve")


def test_a_flat_battery_stops_its_creature_for_good_and_a_peer_carries_its_task() -> None:
    s = run_inproc(with_robot("paper", "r3:battery=150"), 1)
    flat = [e for e in s.events if e.reason == "flat"]
    killed = [e for e in s.events if e.kind == "killed" and e.creature == "r3"]
    assert [e.creature for e in flat] == ["r3"] and killed and killed[0].tick == flat[0].tick + 1
    task = next(t for t in s.tasks if t.creature == "r3")
    assert (task.status, task.by, task.handovers) == ("done", "r2", 1)
    assert [e.creature for e in s.events if e.kind == "task_adopted"] == ["r2"]
    assert not s.checks.audit["power"].count
