"""What the page may send a run: every control is decoded strictly and checked before anything reaches the world."""

from __future__ import annotations

import math
from dataclasses import replace

import pytest

from coop_actors.view.controls import (
    OPS,
    REPLAY_UNSUPPORTED,
    AddObstacleCtl,
    ControlError,
    ControlMsg,
    Facts,
    FollowMsg,
    KillCtl,
    MoveCtl,
    MoveObjectCtl,
    Order,
    SeekMsg,
    order_of,
    parse_client,
)
from protocol.messages import (
    AddObstacle,
    Continue,
    Heal,
    KillCreature,
    MoveObject,
    MoveTo,
    Pause,
    RemoveObject,
    RestartCreature,
    Retrieve,
    SetFaults,
    SetRobotFaults,
    Sleep,
    StartPartition,
)

FACTS = Facts(
    run="paper-1-abc123",
    tick=57,
    radius=400.0,
    creatures={"r1": True, "r2": False, "r3": True},
    objects={"Cylinder1": 15.0, "Block2": 24 * math.sqrt(2)},
)


def order(text: str, facts: Facts = FACTS) -> Order:
    msg = parse_client(text)
    assert isinstance(msg, ControlMsg)
    return order_of(msg.control, facts, seq=7)


def refusal(text: str, facts: Facts = FACTS) -> ControlError:
    with pytest.raises(ControlError) as info:
        order(text, facts)
    return info.value


def test_a_retrieve_becomes_the_operator_command_coop_cmd_sends() -> None:
    o = order('{"type": "control", "id": 3, "control": {"op": "retrieve", "creature": "r3", "object": "Cylinder1"}}')
    assert o.command == Retrieve(
        run="paper-1-abc123", sender="operator", inc=0, seq=7, tick=57, creature="r3", object="Cylinder1"
    )


def test_a_move_is_rounded_to_whole_units_inside_the_work_area() -> None:
    o = order('{"type": "control", "control": {"op": "move", "creature": "r1", "x": -20.4, "y": -299.6}}')
    assert isinstance(o.command, MoveTo) and (o.command.x, o.command.y) == (-20, -300)


def test_an_unknown_creature_is_refused_naming_it_and_the_creatures_there_are() -> None:
    err = refusal('{"type": "control", "control": {"op": "retrieve", "creature": "r9", "object": "Cylinder1"}}')
    assert err.reason == "unknown_creature"
    assert "'r9'" in str(err) and "r1, r2, r3" in str(err)


def test_an_unknown_object_is_refused_naming_it() -> None:
    err = refusal('{"type": "control", "control": {"op": "retrieve", "creature": "r3", "object": "Cylinder99"}}')
    assert err.reason == "unknown_object" and "Cylinder99" in str(err)


def test_a_point_outside_the_work_area_is_refused() -> None:
    err = refusal('{"type": "control", "control": {"op": "move", "creature": "r1", "x": 900, "y": 0}}')
    assert err.reason == "outside_area" and "radius 400" in str(err)


def test_an_object_that_would_stick_out_of_the_work_area_is_refused_with_its_extent() -> None:
    err = refusal('{"type": "control", "control": {"op": "move_object", "name": "Cylinder1", "x": 390, "y": 0}}')
    assert err.reason == "outside_area" and "extent 15" in str(err)
    o = order('{"type": "control", "control": {"op": "move_object", "name": "Cylinder1", "x": 380, "y": 0}}')
    assert isinstance(o.command, MoveObject)


def test_a_point_that_is_not_a_number_is_refused() -> None:
    with pytest.raises(ControlError) as info:
        order_of(MoveCtl(creature="r1", x=math.nan, y=0.0), FACTS, 1)
    assert info.value.reason == "bad_value"


def test_a_new_obstacle_gets_the_first_free_name_and_must_have_a_known_shape_and_a_sane_size() -> None:
    facts = replace(FACTS, objects={**FACTS.objects, "Obstacle1": 10.0})
    o = order_of(AddObstacleCtl(shape="block", size=12.3, x=10, y=20), facts, 1)
    assert isinstance(o.command, AddObstacle)
    assert (o.command.name, o.command.size, o.command.x, o.command.y) == ("Obstacle2", 12, 10, 20)
    for ctl, reason in (
        (AddObstacleCtl(shape="sphere", size=12, x=0, y=0), "bad_value"),
        (AddObstacleCtl(shape="block", size=0, x=0, y=0), "bad_value"),
        (AddObstacleCtl(shape="block", size=12, x=0, y=0, name="r1"), "bad_name"),
        (AddObstacleCtl(shape="block", size=12, x=0, y=0, name="no spaces"), "bad_name"),
        (AddObstacleCtl(shape="block", size=100, x=0, y=320), "outside_area"),
    ):
        with pytest.raises(ControlError) as info:
            order_of(ctl, FACTS, 1)
        assert info.value.reason == reason, ctl


def test_remove_and_sleep_name_what_they_act_on() -> None:
    o = order('{"type": "control", "control": {"op": "remove", "name": "Block2"}}')
    assert isinstance(o.command, RemoveObject) and o.text == "remove Block2"
    o = order('{"type": "control", "control": {"op": "sleep", "creature": "r2"}}')
    assert isinstance(o.command, Sleep)


def test_a_kill_and_a_restart_become_operator_commands_and_a_dead_creature_cannot_be_killed() -> None:
    o = order_of(KillCtl(creature="r1"), FACTS, 9)
    assert isinstance(o.command, KillCreature) and (o.command.creature, o.command.sender) == ("r1", "operator")
    with pytest.raises(ControlError) as info:
        order_of(KillCtl(creature="r2"), FACTS, 9)
    assert info.value.reason == "not_alive"
    o = order('{"type": "control", "control": {"op": "restart", "creature": "r2"}}')
    assert isinstance(o.command, RestartCreature) and o.command.creature == "r2"
    assert refusal('{"type": "control", "control": {"op": "restart", "creature": "r9"}}').reason == "unknown_creature"


def test_nothing_is_sent_to_a_run_that_has_ended() -> None:
    ended = replace(FACTS, ended="done")
    err = refusal('{"type": "control", "control": {"op": "sleep", "creature": "r1"}}', ended)
    assert err.reason == "run_ended" and "has ended (done)" in str(err)


def test_faults_set_live_become_one_set_faults_command_and_an_empty_field_is_no_fault() -> None:
    o = order('{"type": "control", "control": {"op": "faults", "loss": "0.2", "latency": "1..3"}}')
    assert o.command == SetFaults(
        run=FACTS.run, sender="operator", inc=0, seq=7, tick=57, loss=0.2, latency_lo=1, latency_hi=3
    )
    assert o.text == "faults loss=0.2 latency=1..3 dup=0 reorder=0"
    o = order('{"type": "control", "control": {"op": "faults", "dup": "0.5"}}')
    assert isinstance(o.command, SetFaults) and (o.command.loss, o.command.dup, o.command.latency_hi) == (0, 0.5, 1)


def test_a_live_partition_names_known_creatures_and_lasts_the_ticks_asked() -> None:
    o = order('{"type": "control", "control": {"op": "partition", "spec": "r1/r2,r3:oneway", "ticks": 40}}')
    assert isinstance(o.command, StartPartition)
    assert (o.command.groups, o.command.ticks, o.command.oneway) == ([["r1"], ["r2", "r3"]], 40, True)
    assert isinstance(order('{"type": "control", "control": {"op": "heal"}}').command, Heal)


@pytest.mark.parametrize(
    ("control", "reason"),
    [
        ('{"op": "faults", "loss": "1.5"}', "bad_value"),
        ('{"op": "faults", "latency": "3..1"}', "bad_value"),
        ('{"op": "faults", "reorder": "x"}', "bad_value"),
        ('{"op": "partition", "spec": "r1"}', "bad_value"),
        ('{"op": "partition", "spec": "r1/r1"}', "bad_value"),
        ('{"op": "partition", "spec": "r1/r9"}', "unknown_creature"),
        ('{"op": "partition", "spec": "r1/r2", "ticks": 0}', "bad_value"),
    ],
)
def test_a_bad_fault_control_is_refused_naming_the_value(control: str, reason: str) -> None:
    err = refusal(f'{{"type": "control", "control": {control}}}')
    assert err.reason == reason, str(err)


def test_a_replay_refuses_every_control() -> None:
    assert set(REPLAY_UNSUPPORTED) == set(OPS)
    replay = replace(FACTS, unsupported=REPLAY_UNSUPPORTED)
    err = refusal('{"type": "control", "control": {"op": "sleep", "creature": "r1"}}', replay)
    assert err.reason == "unsupported" and "replay" in str(err)


@pytest.mark.parametrize(
    "text",
    [
        "not json",
        '{"type": "control", "control": {"op": "explode", "creature": "r1"}}',
        '{"type": "control", "control": {"op": "sleep", "creature": "r1", "extra": 1}}',
        '{"type": "control", "control": {"op": "move", "creature": "r1", "x": "left", "y": 0}}',
        '{"type": "control", "control": {"op": "retrieve", "creature": "r3"}}',
        '{"type": "teleport"}',
        '{"type": "seek", "tick": "ten"}',
        '{"type": "control", "control": {"op": "sleep", "creature": "' + "r" * 5000 + '"}}',
    ],
)
def test_anything_but_a_known_control_of_the_right_shape_is_malformed(text: str) -> None:
    with pytest.raises(ControlError) as info:
        parse_client(text)
    assert info.value.reason == "malformed"


def test_a_seek_names_its_tick_and_a_follow_its_creature() -> None:
    assert parse_client('{"type": "seek", "tick": 100, "id": 2}') == SeekMsg(tick=100, id=2)
    assert parse_client('{"type": "follow", "creature": "r3"}') == FollowMsg(creature="r3")
    assert parse_client('{"type": "follow", "creature": null}') == FollowMsg(creature=None)


def test_move_object_facts_use_the_circumradius_of_a_block() -> None:
    err = refusal('{"type": "control", "control": {"op": "move_object", "name": "Block2", "x": 370, "y": 0}}')
    assert err.reason == "outside_area"
    assert isinstance(order_of(MoveObjectCtl(name="Block2", x=360, y=0), FACTS, 1).command, MoveObject)


def test_robot_faults_set_live_become_one_command_of_the_run_s_specs_and_a_bad_one_is_refused() -> None:
    o = order('{"type": "control", "control": {"op": "robot", "spec": "slip=0.1; r2:stall=0.02"}}')
    assert isinstance(o.command, SetRobotFaults) and o.command.specs == ["slip=0.1", "r2:stall=0.02"]
    assert o.text == "robot slip=0.1;r2:stall=0.02"
    cleared = order('{"type": "control", "control": {"op": "robot", "spec": "none"}}')
    assert isinstance(cleared.command, SetRobotFaults) and cleared.command.specs == []
    assert refusal('{"type": "control", "control": {"op": "robot", "spec": "r9:slip=0.1"}}').reason == "bad_value"
    assert refusal('{"type": "control", "control": {"op": "robot", "spec": "slip=2"}}').reason == "bad_value"


def test_pause_and_continue_become_the_operators_commands_and_take_no_fields() -> None:
    o = order('{"type": "control", "control": {"op": "pause"}}')
    assert o.command == Pause(run=FACTS.run, sender="operator", inc=0, seq=7, tick=57) and o.text == "pause"
    assert isinstance(order('{"type": "control", "control": {"op": "continue"}}').command, Continue)
    assert refusal('{"type": "control", "control": {"op": "pause", "ticks": 5}}').reason == "malformed"
