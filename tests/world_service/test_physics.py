"""The world step: moves, collisions, arms, towing, encounters and dead bodies."""

from __future__ import annotations

import math
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

import pytest
from helpers.world import mk_body, world
from hypothesis import given, settings
from hypothesis import strategies as st
from msgspec import structs

from protocol.messages import Act, ArmCommand
from protocol.scenario import parse_scenario
from world_service import encounters, physics, sensing
from world_service.geometry import area_excess, body_footprint, cc_radius, gap_to_object, object_footprint, penetration
from world_service.physics import step
from world_service.state import Body, Obj, WorldState, body, holders, initial_state, obj, set_alive

ENV: dict[str, Any] = {"run": "t", "sender": "x", "inc": 0, "seq": 0, "tick": 0}


def act(heading: int | None = None, speed: int = 0, arm: ArmCommand | None = None) -> Act:
    return Act(**ENV, heading=heading, speed=speed, arm=arm)


def test_initial_state_sorts_bodies_and_objects_by_name() -> None:
    sc = parse_scenario(
        {
            "name": "s",
            "radius": 200,
            "creatures": [
                {"name": "r2", "kind": "retriever", "x": 50, "y": 0},
                {"name": "b1", "kind": "beacon", "x": 0, "y": 0, "vision_range": 100},
            ],
            "objects": [{"name": "Z", "shape": "block", "size": 5, "x": -50, "y": 0, "heading": 400}],
        }
    )
    s = initial_state(sc)
    assert [b.name for b in s.bodies] == ["b1", "r2"]
    assert s.tick == 0 and s.radius == 200.0
    assert body(s, "b1").vision_range == 100.0 and obj(s, "Z").heading == 40.0


def test_a_body_moves_along_its_new_heading_by_its_speed() -> None:
    s, events = step(world([mk_body("r1", 0, 0)]), {"r1": act(heading=90, speed=5)})
    b = body(s, "r1")
    assert (b.x, b.y, b.heading) == pytest.approx((0.0, 5.0, 90.0))
    assert b.speed == pytest.approx(5.0) and b.moved
    assert s.tick == 1 and events == []


def test_a_body_without_an_act_stands_still() -> None:
    s, _ = step(world([mk_body("r1", 0, 0, speed=5.0, moved=True)]), {})
    b = body(s, "r1")
    assert (b.x, b.y, b.speed, b.moved) == (0.0, 0.0, 0.0, False)


def test_a_negative_speed_is_treated_as_zero() -> None:
    s, _ = step(world([mk_body("r1", 0, 0)]), {"r1": act(heading=180, speed=-7)})
    assert body(s, "r1").x == 0.0 and body(s, "r1").heading == 180.0


def test_a_body_stops_at_contact_with_an_obstacle() -> None:
    s, _ = step(world([mk_body("r1", 0, 0)], [Obj("B", "block", 10.0, 25.0, 0.0)]), {"r1": act(heading=0, speed=20)})
    b = body(s, "r1")
    assert b.x == pytest.approx(5.0, abs=0.05) and b.x <= 5.0 + 1e-9
    assert b.speed == pytest.approx(b.x)


def test_a_body_stops_at_the_edge_of_the_work_area() -> None:
    s, _ = step(world([mk_body("r1", 80, 0)], radius=100.0), {"r1": act(heading=0, speed=30)})
    assert body(s, "r1").x == pytest.approx(90.0, abs=0.05)
    assert body(s, "r1").x + 10.0 <= 100.0 + 1e-9


def test_a_fast_body_does_not_jump_over_a_thin_obstacle() -> None:
    s, _ = step(
        world([mk_body("r1", -100, 0)], [Obj("C", "cylinder", 2.0, 0.0, 0.0)]), {"r1": act(heading=0, speed=300)}
    )
    assert body(s, "r1").x == pytest.approx(-12.0, abs=0.2)


def test_two_bodies_moving_into_each_other_both_stay_put() -> None:
    s0 = world([mk_body("a", 0, 0), mk_body("b", 30, 0)])
    s, _ = step(s0, {"a": act(heading=0, speed=6), "b": act(heading=180, speed=6)})
    assert (body(s, "a").x, body(s, "b").x) == (0.0, 30.0)
    assert not body(s, "a").moved and body(s, "a").heading == 0.0 and body(s, "b").heading == 180.0


def test_a_body_moving_into_a_standing_one_is_reverted() -> None:
    s, _ = step(world([mk_body("a", 0, 0), mk_body("b", 25, 0)]), {"a": act(heading=0, speed=10)})
    assert body(s, "a").x == 0.0


def test_bodies_may_follow_each_other_in_a_line() -> None:
    s0 = world([mk_body("a", 0, 0), mk_body("b", 25, 0)])
    s, _ = step(s0, {"a": act(heading=0, speed=4), "b": act(heading=0, speed=4)})
    assert (body(s, "a").x, body(s, "b").x) == (4.0, 29.0)


def test_a_revert_spreads_along_a_chain_of_bodies() -> None:
    # c is blocked by a wall; b runs into c's old spot, so b is reverted too, and then a.
    s0 = world([mk_body("a", 0, 0), mk_body("b", 21, 0), mk_body("c", 42, 0)], [Obj("W", "block", 5.0, 57.0, 0.0)])
    s, _ = step(s0, {n: act(heading=0, speed=3) for n in "abc"})
    assert [body(s, n).x for n in "abc"] == [0.0, 21.0, 42.0]


def test_an_arm_extends_and_turns() -> None:
    s, _ = step(world([mk_body("r1", 0, 0)]), {"r1": act(arm=ArmCommand(extend=True, direction=270))})
    assert body(s, "r1").arm_extended and body(s, "r1").arm_direction == 270.0


def test_a_grasp_within_arm_length_succeeds() -> None:
    s0 = world([mk_body("r1", 0, 0)], [Obj("C", "cylinder", 5.0, 22.0, 0.0)])
    s, events = step(s0, {"r1": act(arm=ArmCommand(extend=True, grasp="C"))})
    assert body(s, "r1").holding == "C" and obj(s, "C").held_by == "r1"
    assert [(e.kind, e.creature, e.object, e.tick) for e in events] == [("grasped", "r1", "C", 1)]


@pytest.mark.parametrize(
    ("arm", "where", "reason"),
    [
        (ArmCommand(extend=False, grasp="C"), 22.0, "arm_retracted"),
        (ArmCommand(extend=True, grasp="C"), 24.0, "out_of_reach"),
        (ArmCommand(extend=True, grasp="Nope"), 22.0, "no_such_object"),
    ],
)
def test_a_grasp_that_cannot_succeed_is_refused_with_its_reason(arm: ArmCommand, where: float, reason: str) -> None:
    s0 = world([mk_body("r1", 0, 0)], [Obj("C", "cylinder", 5.0, where, 0.0)])
    s, events = step(s0, {"r1": act(arm=arm)})
    assert body(s, "r1").holding is None
    assert [(e.kind, e.reason) for e in events] == [("grasp_refused", reason)]


def test_a_grasp_of_an_object_held_by_another_creature_is_usurped() -> None:
    s0 = world(
        [mk_body("r1", 0, 0), mk_body("r2", 44, 0, holding="C", arm_extended=True)],
        [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r2")],
    )
    s, events = step(s0, {"r1": act(arm=ArmCommand(extend=True, grasp="C"))})
    assert obj(s, "C").held_by == "r2"
    assert [(e.kind, e.creature, e.reason) for e in events] == [("grasp_refused", "r1", "usurped")]


def test_a_grasp_while_holding_something_else_is_refused() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="A", arm_extended=True)],
        [Obj("A", "cylinder", 3.0, -15.0, 0.0, held_by="r1"), Obj("C", "cylinder", 5.0, 22.0, 0.0)],
    )
    s, events = step(s0, {"r1": act(arm=ArmCommand(extend=True, grasp="C"))})
    assert body(s, "r1").holding == "A"
    assert [(e.kind, e.reason) for e in events] == [("grasp_refused", "already_holding")]


def test_grasping_what_it_already_holds_changes_nothing() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True)], [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r1")]
    )
    s, events = step(s0, {"r1": act(arm=ArmCommand(extend=True, grasp="C"))})
    assert body(s, "r1").holding == "C" and events == []


def test_the_nearest_of_two_simultaneous_grasps_wins() -> None:
    s0 = world([mk_body("far", 0, 0), mk_body("near", 43, 0)], [Obj("C", "cylinder", 5.0, 22.0, 0.0)])
    grab = act(arm=ArmCommand(extend=True, grasp="C"))
    s, events = step(s0, {"far": grab, "near": grab})
    assert obj(s, "C").held_by == "near" and body(s, "far").holding is None
    assert [(e.kind, e.creature) for e in events] == [("grasped", "near"), ("grasp_refused", "far")]
    assert events[1].reason == "usurped"


def test_a_tie_between_simultaneous_grasps_goes_to_the_first_name() -> None:
    s0 = world([mk_body("zed", 0, 0), mk_body("amy", 44, 0)], [Obj("C", "cylinder", 5.0, 22.0, 0.0)])
    grab = act(arm=ArmCommand(extend=True, grasp="C"))
    s, _ = step(s0, {"zed": grab, "amy": grab})
    assert obj(s, "C").held_by == "amy"


def test_releasing_drops_the_object_where_it_is() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True)], [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r1")]
    )
    s, events = step(s0, {"r1": act(heading=180, speed=5, arm=ArmCommand(extend=True, release=True))})
    assert obj(s, "C").held_by is None and (obj(s, "C").x, obj(s, "C").y) == (22.0, 0.0)
    assert body(s, "r1").arm_extended and body(s, "r1").x == pytest.approx(-5.0)
    assert [(e.kind, e.object, e.x, e.y) for e in events] == [("released", "C", 22, 0)]


def test_retracting_the_arm_releases_the_object() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True)], [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r1")]
    )
    s, events = step(s0, {"r1": act(arm=ArmCommand(extend=False))})
    assert body(s, "r1").holding is None and not body(s, "r1").arm_extended
    assert [e.kind for e in events] == ["released"]


def test_a_towed_object_follows_its_holder() -> None:
    s0 = world([mk_body("r1", 0, 0)], [Obj("C", "cylinder", 5.0, 22.0, 0.0)])
    s, _ = step(s0, {"r1": act(heading=90, speed=5, arm=ArmCommand(extend=True, grasp="C"))})
    assert (obj(s, "C").x, obj(s, "C").y) == pytest.approx((22.0, 5.0))
    s, _ = step(s, {"r1": act(heading=180, speed=5)})
    assert (obj(s, "C").x, obj(s, "C").y) == pytest.approx((17.0, 5.0))
    assert body(s, "r1").holding == "C"


def test_a_towed_object_is_stopped_by_an_obstacle() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True)],
        [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r1"), Obj("W", "block", 5.0, 40.0, 0.0)],
    )
    s, _ = step(s0, {"r1": act(heading=0, speed=10)})
    assert obj(s, "C").x == pytest.approx(30.0, abs=0.05) and obj(s, "C").x <= 30.0 + 1e-9
    assert body(s, "r1").x == pytest.approx(obj(s, "C").x - 22.0)


def test_a_towed_object_stays_inside_the_work_area() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True)],
        [Obj("C", "block", 5.0, 22.0, 0.0, held_by="r1")],
        radius=40.0,
    )
    s, _ = step(s0, {"r1": act(heading=0, speed=20)})
    assert area_excess(object_footprint(obj(s, "C")), 40.0) <= 1e-9
    assert obj(s, "C").x > 22.0


def test_a_towed_object_runs_into_another_creature() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True), mk_body("r2", 45, 0)],
        [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r1")],
    )
    s, _ = step(s0, {"r1": act(heading=0, speed=10)})
    assert body(s, "r1").x == 0.0 and obj(s, "C").x == 22.0


def test_an_encounter_is_reported_once_when_one_ring_would_register_the_other() -> None:
    s0 = world([mk_body("a", 0, 0), mk_body("b", 25, 0, range_factor=3.0)])
    s, events = step(s0, {})
    assert [(e.kind, e.creature, e.other) for e in events] == [("encounter", "a", "b")]
    assert s.encounters == (("a", "b"),)
    s, events = step(s, {})
    assert events == []
    s, events = step(s, {"b": act(heading=0, speed=10)})
    assert s.encounters == (("a", "b"),) and events == []  # 35 apart: b's 30-unit ring still reaches a's rim
    s, events = step(s, {"b": act(heading=0, speed=10)})
    assert s.encounters == () and events == []


def test_a_dead_body_neither_moves_nor_blocks_others() -> None:
    s0 = set_alive(world([mk_body("a", 0, 0), mk_body("d", 25, 0)]), "d", False)
    s, events = step(s0, {"a": act(heading=0, speed=10), "d": act(heading=90, speed=10)})
    assert body(s, "a").x == 10.0 and (body(s, "d").x, body(s, "d").y) == (25.0, 0.0)
    assert events == [] and s.encounters == ()


def test_a_dying_body_drops_what_it_holds_and_can_be_revived() -> None:
    s0 = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True)], [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r1")]
    )
    s = set_alive(s0, "r1", False)
    assert obj(s, "C").held_by is None and body(s, "r1").holding is None and not body(s, "r1").alive
    s = set_alive(s, "r1", True)
    assert body(s, "r1").alive
    s, _ = step(s, {"r1": act(heading=0, speed=3)})
    assert body(s, "r1").x == 3.0 and obj(s, "C").x == 22.0


def test_bodies_that_start_overlapping_may_separate_but_not_close_in() -> None:
    s0 = world([mk_body("a", 0, 0), mk_body("b", 15, 0)])
    s, _ = step(s0, {"a": act(heading=180, speed=2)})
    assert body(s, "a").x == -2.0
    s, _ = step(s0, {"a": act(heading=0, speed=2)})
    assert body(s, "a").x == 0.0


# ---------------------------------------------------------------- properties

RADIUS = 120.0
NAMES = ["a", "b", "c", "d", "e", "f"]
OBJECTS = ["P", "Q", "R", "S"]


@st.composite
def layouts(draw: st.DrawFn) -> WorldState:
    """A small crowded world with no interpenetration, some objects already in tow."""
    bodies: list[Body] = []
    objects: dict[str, Obj] = {}
    placed: list[tuple[float, float, float]] = []

    def free(x: float, y: float, r: float) -> bool:
        return math.hypot(x, y) + r <= RADIUS and all(math.hypot(x - px, y - py) > r + q for px, py, q in placed)

    coord = st.floats(-RADIUS, RADIUS, allow_nan=False)
    for name in OBJECTS:
        o = Obj(
            name,
            draw(st.sampled_from(["cylinder", "block", "triangle"])),
            draw(st.floats(3.0, 12.0)),
            draw(coord),
            draw(coord),
        )
        o = structs.replace(o, heading=draw(st.floats(0.0, 359.0)))
        if free(o.x, o.y, cc_radius(o)):
            objects[name] = o
            placed.append((o.x, o.y, cc_radius(o)))
    for name in NAMES:
        r, arm = draw(st.floats(5.0, 12.0)), draw(st.floats(0.0, 25.0))
        x, y, near = draw(coord), draw(coord), None
        park: bool = draw(st.booleans())
        if objects and park:
            # Park next to an object, often within arm's reach, so grasps and towing happen for real.
            near = objects[draw(st.sampled_from(sorted(objects)))]
            a, gap = math.radians(draw(st.floats(0.0, 359.0))), draw(st.floats(0.0, 12.0))
            x, y = (
                near.x + (cc_radius(near) + r + gap) * math.cos(a),
                near.y + (cc_radius(near) + r + gap) * math.sin(a),
            )
        if not free(x, y, r):
            continue
        b = mk_body(name, x, y, radius=r, arm_length=arm, arm_extended=True)
        if near is not None and near.held_by is None and draw(st.booleans()):
            b = structs.replace(b, holding=near.name, arm_length=max(arm, gap_to_object(x, y, r, near)))
            objects[near.name] = structs.replace(near, held_by=name)
        bodies.append(b)
        placed.append((x, y, r))
    return world(bodies, list(objects.values()), radius=RADIUS)


arms = st.one_of(
    st.none(),
    st.builds(
        ArmCommand,
        extend=st.sampled_from([True, True, False]),
        direction=st.none() | st.integers(0, 359),
        grasp=st.none() | st.sampled_from([*OBJECTS, "Nope"]),
        release=st.sampled_from([False, False, True]),
    ),
)
acts = st.builds(act, heading=st.none() | st.integers(0, 359), speed=st.integers(-5, 60), arm=arms)
plans = st.lists(st.dictionaries(st.sampled_from(NAMES), acts), min_size=1, max_size=4)


def assert_sound(s: WorldState) -> None:
    held = {o.name: o for o in s.objects if o.held_by is not None}
    towed = {b.holding for b in s.bodies if b.holding is not None}
    assert towed == set(held)
    for b in s.bodies:
        if b.holding is not None:
            assert b.name in holders(held[b.holding])
    assert all(len(holders(o)) == 1 for o in held.values()) or s.grasp == "paper"
    parts = [(b.name, body_footprint(b)) for b in s.bodies if b.alive]
    parts += [(o.held_by or o.name, object_footprint(o)) for o in s.objects]
    for i, (owner_a, a) in enumerate(parts):
        assert area_excess(a, s.radius) <= 1e-6
        for owner_b, other in parts[i + 1 :]:
            free_pair = owner_a in OBJECTS and owner_b in OBJECTS
            if owner_a != owner_b and not free_pair:
                assert penetration(a, other) <= 1e-6, (owner_a, owner_b)


@settings(max_examples=50, deadline=None)
@given(layouts(), plans)
def test_no_body_or_towed_object_ever_interpenetrates_or_leaves_the_area(
    s: WorldState, script: list[dict[str, Act]]
) -> None:
    assert_sound(s)
    for actions in script:
        s, _ = step(s, actions)
        assert_sound(s)


@settings(max_examples=40, deadline=None)
@given(layouts(), st.dictionaries(st.sampled_from(NAMES), acts), st.randoms(use_true_random=False))
def test_the_order_of_the_actions_never_changes_the_result(s: WorldState, actions: dict[str, Act], rnd: Any) -> None:
    items = list(actions.items())
    rnd.shuffle(items)
    assert step(s, actions) == step(s, dict(items))
    assert step(s, actions) == step(s, dict(reversed(items)))


@st.composite
def crowds(draw: st.DrawFn) -> WorldState:
    """Two objects with creatures packed around them, all within reach of one or both."""
    objects = [Obj("P", "block", 8.0, -14.0, 0.0, 45.0), Obj("Q", "cylinder", 8.0, 14.0, 0.0)]
    bodies: list[Body] = []
    for name in NAMES:
        o = draw(st.sampled_from(objects))
        a, gap = math.radians(draw(st.floats(0.0, 359.0))), draw(st.floats(0.0, 6.0))
        reach = (8.0 if o.shape == "cylinder" else 8.0 * math.sqrt(2.0)) + 6.0 + gap
        b = mk_body(name, o.x + reach * math.cos(a), o.y + reach * math.sin(a), radius=6.0, arm_extended=True)
        clear = all(penetration(body_footprint(b), object_footprint(x)) <= 0 for x in objects)
        if clear and all(math.hypot(b.x - c.x, b.y - c.y) > 12.0 for c in bodies):
            bodies.append(b)
    return world(bodies, objects, radius=RADIUS)


@settings(max_examples=40, deadline=None)
@given(crowds(), st.dictionaries(st.sampled_from(NAMES), st.sampled_from(["P", "Q"])))
def test_each_object_gets_at_most_one_holder_when_many_grab_it(s: WorldState, grabs: dict[str, str]) -> None:
    actions = {n: act(arm=ArmCommand(extend=True, grasp=o)) for n, o in grabs.items()}
    s2, events = step(s, actions)
    grasped = [e.object for e in events if e.kind == "grasped"]
    assert len(grasped) == len(set(grasped))
    holders = [b.holding for b in s2.bodies if b.holding is not None]
    assert len(holders) == len(set(holders))
    answered = sorted(e.creature for e in events if e.kind in ("grasped", "grasp_refused"))
    assert answered == sorted(n for n in grabs if n in {b.name for b in s.bodies})


@contextmanager
def vectorised_always() -> Iterator[None]:
    """Every path the numpy way, whatever the number of bodies (the plain-Python paths off)."""
    saved = physics.SCALAR_BODIES, encounters.SCALAR_BODIES
    physics.SCALAR_BODIES = encounters.SCALAR_BODIES = -1
    try:
        yield
    finally:
        physics.SCALAR_BODIES, encounters.SCALAR_BODIES = saved


@settings(max_examples=60, deadline=None)
@given(st.one_of(layouts(), crowds()), plans)
def test_the_plain_and_the_vectorised_paths_step_and_sense_to_the_same_bits(
    s: WorldState, script: list[dict[str, Act]]
) -> None:
    plain = vector = s
    for actions in script:
        plain, plain_events = step(plain, actions)
        with vectorised_always():
            vector, vector_events = step(vector, actions)
            vector_rings = [sensing.proximity(vector, b.name) for b in vector.bodies]
        assert (plain, plain_events) == (vector, vector_events)
        assert [sensing.proximity(plain, b.name) for b in plain.bodies] == vector_rings


# ---------------------------------------------------------------- the paper's grasp rule: the tug-of-war


def paper(s: WorldState) -> WorldState:
    return structs.replace(s, grasp="paper")


def test_under_the_papers_rule_an_arm_latches_onto_an_object_another_creature_holds() -> None:
    s0 = paper(
        world(
            [mk_body("r1", 0, 0), mk_body("r2", 44, 0, holding="C", arm_extended=True)],
            [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r2")],
        )
    )
    s, events = step(s0, {"r1": act(arm=ArmCommand(extend=True, grasp="C"))})
    assert holders(obj(s, "C")) == ("r2", "r1") and body(s, "r1").holding == "C"
    assert [(e.kind, e.creature) for e in events] == [("grasped", "r1")]


def test_under_the_papers_rule_two_simultaneous_grasps_both_latch_on() -> None:
    s0 = paper(world([mk_body("far", 0, 0), mk_body("near", 43, 0)], [Obj("C", "cylinder", 5.0, 22.0, 0.0)]))
    grab = act(arm=ArmCommand(extend=True, grasp="C"))
    s, events = step(s0, {"far": grab, "near": grab})
    assert holders(obj(s, "C")) == ("near", "far")
    assert sorted((e.kind, e.creature) for e in events) == [("grasped", "far"), ("grasped", "near")]


def _tug(**kw: Any) -> WorldState:
    return paper(
        world(
            [
                mk_body("r1", 0, 0, holding="C", arm_extended=True),
                mk_body("r2", 44, 0, holding="C", arm_extended=True),
            ],
            [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r1", co_holders=("r2",))],
            **kw,
        )
    )


def test_two_holders_pulling_apart_at_one_speed_hold_the_object_where_it_is() -> None:
    s, _ = step(_tug(), {"r1": act(heading=180, speed=5), "r2": act(heading=0, speed=5)})
    assert (obj(s, "C").x, obj(s, "C").y) == pytest.approx((22.0, 0.0))
    assert (body(s, "r1").x, body(s, "r2").x) == pytest.approx((0.0, 44.0))
    assert (body(s, "r1").heading, body(s, "r2").heading) == (180.0, 0.0)  # each keeps pulling its own way


def test_the_object_moves_with_the_net_pull_and_its_holders_with_it() -> None:
    s, _ = step(_tug(), {"r1": act(heading=90, speed=4), "r2": act(heading=0, speed=2)})
    # The mean of (0, 4) and (2, 0): one rigid unit, holders and tow together.
    assert (obj(s, "C").x, obj(s, "C").y) == pytest.approx((23.0, 2.0))
    assert (body(s, "r1").x, body(s, "r1").y) == pytest.approx((1.0, 2.0))
    assert (body(s, "r2").x, body(s, "r2").y) == pytest.approx((45.0, 2.0))


def test_when_one_holder_lets_go_the_other_tows_alone() -> None:
    s, events = step(_tug(), {"r1": act(arm=ArmCommand(extend=False)), "r2": act(heading=0, speed=5)})
    assert [e.kind for e in events] == ["released"]
    assert holders(obj(s, "C")) == ("r2",) and body(s, "r1").holding is None
    assert obj(s, "C").x == pytest.approx(27.0) and body(s, "r1").x == pytest.approx(0.0)


@settings(max_examples=40, deadline=None)
@given(crowds(), plans)
def test_under_the_papers_rule_nothing_interpenetrates_however_many_latch_on(
    s: WorldState, script: list[dict[str, Act]]
) -> None:
    s = paper(s)
    s, _ = step(s, {b.name: act(arm=ArmCommand(extend=True, grasp="P" if b.x < 0 else "Q")) for b in s.bodies})
    assert_sound(s)
    for actions in script:
        s, _ = step(s, actions)
        assert_sound(s)


def test_events_are_sorted_and_carry_the_new_tick() -> None:
    s0 = world(
        [mk_body("b", 0, 0, holding="C", arm_extended=True), mk_body("a", 20, 0)],
        [Obj("C", "cylinder", 5.0, -22.0, 0.0, held_by="b"), Obj("D", "cylinder", 5.0, 40.0, 0.0)],
        tick=7,
    )
    actions = {"b": act(arm=ArmCommand(release=True, extend=True)), "a": act(arm=ArmCommand(extend=True, grasp="D"))}
    s, events = step(s0, actions)
    assert [(e.kind, e.creature) for e in events] == [("released", "b"), ("grasped", "a"), ("encounter", "a")]
    assert {e.tick for e in events} == {8} and s.tick == 8
