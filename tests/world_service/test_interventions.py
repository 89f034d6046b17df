"""Operator interventions and the checks of operator commands."""

from __future__ import annotations

from typing import Any

import pytest
from helpers.world import mk_body

from protocol.errors import CoopError
from protocol.messages import AddObstacle, Command, MoveObject, MoveTo, RemoveObject, Retrieve, Sleep, Wakeup
from world_service.interventions import InterventionError, apply_intervention, check_command_target
from world_service.state import Obj, WorldState, body, find_obj, obj

ENV: dict[str, Any] = {"run": "t", "sender": "operator", "inc": 0, "seq": 0, "tick": 0}


def start() -> WorldState:
    return WorldState(
        tick=3,
        radius=400.0,
        bodies=(mk_body("r1", 10, 20), mk_body("r2", 100, 0, holding="Held", arm_extended=True)),
        objects=(Obj("Block1", "block", 10.0, -100.0, 0.0), Obj("Held", "cylinder", 5.0, 122.0, 0.0, held_by="r2")),
    )


def test_moving_an_object_puts_it_at_the_new_place() -> None:
    s = apply_intervention(start(), MoveObject(**ENV, name="Block1", x=-50, y=60))
    assert (obj(s, "Block1").x, obj(s, "Block1").y) == (-50.0, 60.0)
    assert s.tick == 3


def test_moving_a_held_object_releases_it_from_its_holder() -> None:
    s = apply_intervention(start(), MoveObject(**ENV, name="Held", x=0, y=-200))
    assert obj(s, "Held").held_by is None and body(s, "r2").holding is None
    assert body(s, "r2").arm_extended


def test_adding_an_obstacle_keeps_objects_sorted_by_name() -> None:
    s = apply_intervention(start(), AddObstacle(**ENV, name="Aaa", shape="triangle", size=12, x=0, y=150, heading=30))
    assert [o.name for o in s.objects] == ["Aaa", "Block1", "Held"]
    assert obj(s, "Aaa") == Obj("Aaa", "triangle", 12.0, 0.0, 150.0, 30.0)


def test_removing_a_held_object_frees_its_holder() -> None:
    s = apply_intervention(start(), RemoveObject(**ENV, name="Held"))
    assert find_obj(s, "Held") is None and body(s, "r2").holding is None


@pytest.mark.parametrize(
    ("cmd", "message"),
    [
        (MoveObject(**ENV, name="Foo", x=0, y=0), "no object named 'Foo'"),
        (RemoveObject(**ENV, name="Foo"), "no object named 'Foo'"),
        (MoveObject(**ENV, name="Block1", x=900, y=0), "Block1 at (900, 0) is outside the work area of radius 400"),
        (MoveObject(**ENV, name="Block1", x=0, y=395), "Block1 at (0, 395) is outside the work area of radius 400"),
        (
            AddObstacle(**ENV, name="Block9", shape="block", size=5, x=10, y=20),
            "Block9 at (10, 20) would overlap r1",
        ),
        (MoveObject(**ENV, name="Block1", x=25, y=20), "Block1 at (25, 20) would overlap r1"),
        (
            AddObstacle(**ENV, name="Block1", shape="block", size=5, x=0, y=0),
            "name 'Block1' is already used by an object",
        ),
        (AddObstacle(**ENV, name="r2", shape="block", size=5, x=0, y=0), "name 'r2' is already used by a creature"),
        (AddObstacle(**ENV, name="Flat", shape="block", size=0, x=0, y=0), "Flat: size must be > 0, got 0"),
    ],
)
def test_an_impossible_intervention_is_refused_with_a_message_naming_the_value(
    cmd: MoveObject | AddObstacle | RemoveObject, message: str
) -> None:
    before = start()
    with pytest.raises(InterventionError) as info:
        apply_intervention(before, cmd)
    assert str(info.value) == message
    assert before == start()


def test_an_intervention_error_is_a_coop_error() -> None:
    assert issubclass(InterventionError, CoopError)


def test_an_object_dropped_onto_another_object_is_refused_naming_it() -> None:
    # Objects never overlap (the `objects` checker); an operator's drop that would make them is refused.
    with pytest.raises(InterventionError, match=r"Block1 at \(125, 5\) would overlap "):
        apply_intervention(start(), MoveObject(**ENV, name="Block1", x=125, y=5))


def test_an_object_moved_onto_its_own_old_place_is_not_refused_by_itself() -> None:
    before = obj(start(), "Block1")
    s = apply_intervention(start(), MoveObject(**ENV, name="Block1", x=before.x + 1, y=before.y))
    assert obj(s, "Block1").x == before.x + 1


@pytest.mark.parametrize(
    "cmd",
    [
        Retrieve(**ENV, creature="r1", object="Block1"),
        MoveTo(**ENV, creature="r2", x=-399, y=0),
        Sleep(**ENV, creature="r1"),
        Wakeup(**ENV, creature="r2"),
        MoveObject(**ENV, name="Block1", x=0, y=-100),
        RemoveObject(**ENV, name="Held"),
    ],
)
def test_a_sound_command_passes_its_check(cmd: Command) -> None:
    check_command_target(start(), cmd)


@pytest.mark.parametrize(
    ("cmd", "message"),
    [
        (Retrieve(**ENV, creature="r9", object="Block1"), "no creature named 'r9'"),
        (Retrieve(**ENV, creature="r1", object="Nope"), "no object named 'Nope'"),
        (MoveTo(**ENV, creature="r1", x=900, y=0), "(900, 0) is outside the work area of radius 400"),
        (Sleep(**ENV, creature="zz"), "no creature named 'zz'"),
        (Wakeup(**ENV, creature="zz"), "no creature named 'zz'"),
        (AddObstacle(**ENV, name="Block9", shape="block", size=5, x=10, y=20), "Block9 at (10, 20) would overlap r1"),
    ],
)
def test_a_command_with_a_bad_target_fails_its_check(cmd: Command, message: str) -> None:
    with pytest.raises(InterventionError) as info:
        check_command_target(start(), cmd)
    assert str(info.value) == message
