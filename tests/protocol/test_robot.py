"""Robot-fault plans, their hashed decisions and the --robot notation."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol.errors import ScenarioError
from protocol.robot import FAIR, RobotFaults, RobotPhase, RobotPlan, fair_robot, robot_draw, robot_gauss
from protocol.robot_notation import format_robot, normal_robot, parse_robot_specs
from protocol.scenario import parse_scenario

NAMES = st.text(alphabet="abcdefghr0123456789", min_size=1, max_size=6)


@given(st.integers(0, 2**31), NAMES, st.integers(1, 9), st.integers(0, 10**6), st.sampled_from(["slip", "stall"]))
def test_a_draw_is_a_pure_function_of_its_key_and_lies_in_the_unit_interval(
    seed: int, name: str, inc: int, tick: int, kind: str
) -> None:
    u = robot_draw(seed, name, inc, tick, kind)
    assert 0.0 <= u < 1.0
    assert u == robot_draw(seed, name, inc, tick, kind)


def test_draws_of_different_incarnations_ticks_and_kinds_differ() -> None:
    base = robot_draw(1, "r1", 1, 10, "slip")
    others = {
        robot_draw(1, "r1", 2, 10, "slip"),
        robot_draw(1, "r1", 1, 11, "slip"),
        robot_draw(1, "r1", 1, 10, "stall"),
    }
    assert base not in others


def test_gaussian_draws_have_about_zero_mean_and_unit_spread() -> None:
    xs = [robot_gauss(7, "r1", 1, t, "drift") for t in range(4000)]
    mean = sum(xs) / len(xs)
    var = sum((x - mean) ** 2 for x in xs) / len(xs)
    assert abs(mean) < 0.06 and 0.9 < var < 1.1


def test_an_override_changes_only_the_fields_it_sets_and_only_for_its_creature() -> None:
    plan = RobotPlan(sonar_miss=0.1, creatures={"r2": RobotFaults(stall=0.2)})
    assert plan.of("r1").sonar_miss == 0.1 and plan.of("r1").stall == 0.0
    assert plan.of("r2").sonar_miss == 0.1 and plan.of("r2").stall == 0.2


def test_a_live_phase_replaces_the_plan_from_its_start_tick_on() -> None:
    plan = RobotPlan(slip=0.1).with_phase(RobotPhase(start=50, faults=RobotFaults(grasp_fail=0.5)))
    assert plan.of("r1", 49).slip == 0.1 and plan.of("r1", 49).grasp_fail == 0.0
    assert plan.of("r1", 50).slip == 0.0 and plan.of("r1", 50).grasp_fail == 0.5


def test_a_perfect_robot_plan_is_empty_and_a_faulty_one_is_not() -> None:
    assert RobotPlan().is_empty
    assert not RobotPlan(creatures={"r1": RobotFaults(tow_slip=0.01)}).is_empty


def test_the_notation_reads_back_what_it_writes() -> None:
    plan = parse_robot_specs(["sonar_miss=0.05,slip=0.1,grasp_fail=0.1", "r2:stall=0.01,stall_ticks=8", "battery=600"])
    assert format_robot(plan) == ["sonar_miss=0.05,slip=0.1,grasp_fail=0.1,battery=600", "r2:stall=0.01,stall_ticks=8"]
    assert parse_robot_specs(format_robot(plan)) == plan
    assert normal_robot("r2:stall_ticks=8,stall=0.01") == "r2:stall=0.01,stall_ticks=8"


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("foo=1", "'foo' is not a robot fault"),
        ("slip=2", "Expected `float` <= 1.0 - at `$.slip`"),
        ("slip=x", "slip='x' is not a number"),
        ("r2:", "names no faults"),
        ("stall_ticks=0", "Expected `int` >= 1 - at `$.stall_ticks`"),
        ("slip", "'slip' is not key=value"),
        ("r2:slip=0", "r2's slip would be the default, and an override cannot take away a fault"),
    ],
)
def test_a_bad_spec_is_refused_naming_the_value(spec: str, message: str) -> None:
    with pytest.raises(ScenarioError, match=message.replace("$", r"\$").replace("(", r"\(")):
        parse_robot_specs([spec])


def test_a_spec_for_a_creature_the_scenario_lacks_is_refused() -> None:
    with pytest.raises(ScenarioError, match="no creature named 'r9'"):
        parse_robot_specs(["r9:slip=0.1"], names=["r1", "r2"])


def test_a_scenario_sets_robot_faults_in_its_faults_table_and_names_only_its_creatures() -> None:
    doc = {
        "name": "s",
        "radius": 200,
        "creatures": [{"name": "r1", "kind": "retriever", "x": 0, "y": 0}],
        "faults": {"robot": {"slip": 0.2, "creatures": {"r1": {"grasp_fail": 0.5}}}},
    }
    sc = parse_scenario(doc)
    assert sc.faults.robot.of("r1").slip == 0.2 and sc.faults.robot.of("r1").grasp_fail == 0.5
    doc["faults"] = {"robot": {"creatures": {"r7": {"slip": 0.1}}}}
    with pytest.raises(ScenarioError, match=r"faults\.robot\.creatures: no creature named 'r7'"):
        parse_scenario(doc)


def test_fair_means_every_fault_at_most_its_stated_level() -> None:
    assert fair_robot(RobotFaults(slip=0.1, stall=0.02, stall_ticks=5, vision_bias=-0.01)) == (True, "")
    assert fair_robot(RobotFaults(stall_ticks=50)) == (True, "")  # no stalls drawn: their length is moot
    assert fair_robot(RobotFaults(sonar_miss=1.0)) == (False, "sonar_miss=1 (over the fair 0.05)")
    assert not fair_robot(RobotFaults(stall=0.01, stall_ticks=6))[0]
    assert not fair_robot(RobotFaults(vision_misread=0.06))[0]
    assert fair_robot(RobotFaults(vision_bias=-0.02)) == (False, "vision_bias=-0.02 (over the fair 0.01)")
    assert set(FAIR) <= set(RobotFaults.__struct_fields__)
