"""The proximity ring, vision (locate and identify) and the observation built from them."""

from __future__ import annotations

import math
import random
from typing import Any

import msgspec
import numpy as np
import pytest
import shapely
from helpers.world import mk_body, world
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point

from protocol.messages import Observation, Ping, SenseRequest, VisionResult
from world_service.geometry import cc_radius, object_geometry
from world_service.sensing import identify_at, locate, observe, proximity
from world_service.state import Body, Obj, WorldState, set_alive

ENV: dict[str, Any] = {"run": "t", "sender": "world", "inc": 0, "seq": 1, "tick": 1}


def beacon(name: str, x: float, y: float, **kw: Any) -> Body:
    return mk_body(name, x, y, **({"kind": "beacon", "vision_range": 300.0} | kw))


# ---------------------------------------------------------------- the proximity ring


def test_nothing_within_range_gives_no_ping() -> None:
    assert proximity(world([mk_body("r1", 0, 0), mk_body("r2", 31, 0)]), "r1") is None


def test_the_ring_reports_the_angle_and_distance_of_the_nearest_body() -> None:
    s = world([mk_body("r1", 0, 0), mk_body("r2", 0, 27), mk_body("r3", 29, 0)])
    assert proximity(s, "r1") == Ping(angle=90, distance=17)


def test_the_ring_hits_the_near_face_of_a_block() -> None:
    s = world([mk_body("r1", 0, 0)], [Obj("B", "block", 5.0, -20.0, 0.0)])
    assert proximity(s, "r1") == Ping(angle=180, distance=15)


def test_the_ring_hits_a_triangle_edge() -> None:
    # A triangle pointing away (heading 0) presents a flat edge at x = centre - size / 2.
    s = world([mk_body("r1", 0, 0)], [Obj("T", "triangle", 8.0, 22.0, 0.0)])
    assert proximity(s, "r1") == Ping(angle=0, distance=18)


def test_the_ring_sees_the_work_area_boundary() -> None:
    assert proximity(world([mk_body("r1", 0, -85)], radius=100.0), "r1") == Ping(angle=270, distance=15)


def test_the_ring_ignores_the_object_it_tows() -> None:
    s = world(
        [mk_body("r1", 0, 0, holding="C", arm_extended=True)], [Obj("C", "cylinder", 5.0, 15.0, 0.0, held_by="r1")]
    )
    assert proximity(s, "r1") is None


def test_the_ring_sees_an_object_towed_by_another_creature() -> None:
    s = world(
        [mk_body("r1", 0, 0), mk_body("r2", 40, 0, holding="C", arm_extended=True)],
        [Obj("C", "cylinder", 5.0, 22.0, 0.0, held_by="r2")],
    )
    assert proximity(s, "r1") == Ping(angle=0, distance=17)


def test_dead_bodies_are_invisible_to_the_ring() -> None:
    s = set_alive(world([mk_body("r1", 0, 0), mk_body("r2", 25, 0)]), "r2", False)
    assert proximity(s, "r1") is None


def test_the_range_scales_with_the_range_factor() -> None:
    s = world([mk_body("r1", 0, 0, range_factor=4.0), mk_body("r2", 45, 0)])
    assert proximity(s, "r1") == Ping(angle=0, distance=35)


def _brute_force_ring(s: WorldState, me: Body) -> np.ndarray:
    """Distance along each 1-degree ray to the nearest obstruction, by shapely intersections."""
    reach = me.range_factor * me.radius
    a = np.radians(np.arange(360))
    rays = shapely.linestrings(
        np.stack(
            [np.full(360, me.x), np.full(360, me.y), me.x + reach * np.cos(a), me.y + reach * np.sin(a)], axis=1
        ).reshape(360, 2, 2)
    )
    outlines = [
        Point(b.x, b.y).buffer(b.radius, quad_segs=256).exterior for b in s.bodies if b.alive and b.name != me.name
    ]
    for o in s.objects:
        if o.held_by != me.name:
            geom = Point(o.x, o.y).buffer(o.size, quad_segs=256) if o.shape == "cylinder" else object_geometry(o)
            outlines.append(geom.exterior)
    outlines.append(Point(0, 0).buffer(s.radius, quad_segs=256).exterior)
    hits = shapely.intersection(rays[:, None], np.array(outlines, dtype=object)[None, :])
    d = shapely.distance(Point(me.x, me.y), hits)
    d = np.where(np.isnan(d), np.inf, d)
    out: np.ndarray = d.min(axis=1)
    return out


def _random_world(rnd: random.Random, n_bodies: int, n_objects: int, radius: float = 150.0) -> WorldState:
    placed: list[tuple[float, float, float]] = []
    bodies: list[Body] = []
    objects: list[Obj] = []

    def spot(r: float) -> tuple[float, float] | None:
        for _ in range(30):
            x, y = rnd.uniform(-radius, radius), rnd.uniform(-radius, radius)
            if math.hypot(x, y) + r <= radius and all(math.hypot(x - px, y - py) > r + q + 0.5 for px, py, q in placed):
                placed.append((x, y, r))
                return x, y
        return None

    for i in range(n_objects):
        shape = rnd.choice(["cylinder", "block", "triangle"])
        size = rnd.uniform(3.0, 15.0)
        o = Obj(f"O{i}", shape, size, 0.0, 0.0, rnd.uniform(0.0, 360.0))  # type: ignore[arg-type]
        at = spot(cc_radius(o))
        if at is not None:
            objects.append(msgspec.structs.replace(o, x=at[0], y=at[1]))
    for i in range(n_bodies):
        r = rnd.uniform(5.0, 12.0)
        at = spot(r)
        if at is not None:
            bodies.append(mk_body(f"r{i}", at[0], at[1], radius=r, range_factor=rnd.uniform(1.5, 6.0)))
    return world(bodies, objects, radius=radius)


@settings(max_examples=15, deadline=None)
@given(st.randoms(use_true_random=False), st.integers(0, 12), st.integers(1, 8))
def test_the_ring_agrees_with_a_brute_force_shapely_ray_cast(rnd: random.Random, n_objects: int, n_bodies: int) -> None:
    s = _random_world(rnd, n_bodies, n_objects)
    for me in s.bodies:
        brute = _brute_force_ring(s, me)
        ping = proximity(s, me.name)
        if not np.isfinite(brute.min()):
            # Nothing within reach by shapely; a return at the very rim is the true circle's, which the
            # 256-segment polygon falls inside of by its chord error.
            assert ping is None or ping.distance >= me.range_factor * me.radius - 0.51
            continue
        assert ping is not None
        assert abs(ping.distance - brute.min()) <= 0.51
        assert brute[ping.angle] <= brute.min() + 1e-2


def test_the_ring_agrees_with_shapely_in_a_world_with_many_objects() -> None:
    s = _random_world(random.Random(7), 10, 80, radius=250.0)
    assert len(s.objects) > 40
    for me in s.bodies:
        ping, brute = proximity(s, me.name), _brute_force_ring(s, me)
        assert (ping is None) == (not np.isfinite(brute.min()))
        if ping is not None:
            assert abs(ping.distance - brute.min()) <= 0.51


# ---------------------------------------------------------------- vision: locate


def test_a_creature_without_vision_cannot_locate() -> None:
    s = world([mk_body("r1", 0, 0)], [Obj("C", "cylinder", 5.0, 50.0, 0.0)])
    assert locate(s, "r1", "C") == VisionResult(request="locate", found=False, object="C", reason="no_vision")


def test_a_moving_beacon_cannot_locate() -> None:
    s = world([beacon("b1", 0, 0, moved=True)], [Obj("C", "cylinder", 5.0, 50.0, 0.0)])
    assert locate(s, "b1", "C").reason == "moving"


def test_a_beacon_locates_an_object_in_sight() -> None:
    s = world([beacon("b1", 0, 0)], [Obj("C", "cylinder", 5.0, 50.4, -20.6)])
    assert locate(s, "b1", "C") == VisionResult(request="locate", found=True, object="C", x=50, y=-21)


def test_an_unknown_object_is_not_found() -> None:
    assert locate(world([beacon("b1", 0, 0)]), "b1", "Ghost").reason == "not_found"


def test_an_object_beyond_the_vision_range_is_out_of_range() -> None:
    s = world([beacon("b1", -100, 0, vision_range=150.0)], [Obj("C", "cylinder", 5.0, 60.0, 0.0)])
    assert locate(s, "b1", "C").reason == "out_of_range"


def test_objects_in_the_line_of_sight_obstruct_it_nearest_first() -> None:
    s = world(
        [beacon("b1", 0, 0)],
        [
            Obj("Far", "block", 5.0, 60.0, 2.0),
            Obj("Near", "triangle", 6.0, 30.0, 0.0),
            Obj("C", "cylinder", 5.0, 90.0, 0.0),
        ],
    )
    got = locate(s, "b1", "C")
    assert (got.found, got.reason, got.obstructed_by) == (False, "obstructed", ["Near", "Far"])


def test_a_held_object_and_a_creature_standing_in_the_line_of_sight_both_obstruct_it() -> None:
    s = world(
        [beacon("b1", 0, 0), mk_body("r1", 45, 20, holding="H", arm_extended=True), mk_body("r2", 70, 0)],
        [Obj("H", "cylinder", 4.0, 45.0, 2.0, held_by="r1"), Obj("C", "cylinder", 5.0, 90.0, 0.0)],
    )
    assert locate(s, "b1", "C").obstructed_by == ["H", "r2"]  # r1 stands beside the line, its tow in it
    got = identify_at(s, "b1", 90, 3)
    assert (got.found, got.obstructed_by) == (False, ["H", "r2"])


def test_a_creature_beside_the_line_of_sight_or_a_dead_one_does_not_obstruct_it() -> None:
    s = world([beacon("b1", 0, 0), mk_body("r2", 45, 11)], [Obj("C", "cylinder", 5.0, 90.0, 0.0)])
    assert locate(s, "b1", "C").found
    s = world([beacon("b1", 0, 0), mk_body("r2", 45, 0)], [Obj("C", "cylinder", 5.0, 90.0, 0.0)])
    assert locate(s, "b1", "C").obstructed_by == ["r2"]
    assert locate(
        set_alive(s, "r2", False), "b1", "C"
    ).found  # the dead are out of every sensor's model, the ring's too


def test_a_creature_hides_an_object_only_where_it_covers_its_width_as_seen() -> None:
    # r2 (radius 10) stands right in front of a block of size 30: both edges of the block stay in view.
    big = world([beacon("b1", 0, 0), mk_body("r2", 100, 0)], [Obj("B", "block", 30.0, 150.0, 0.0)])
    assert locate(big, "b1", "B").found and identify_at(big, "b1", 125, 0).object == "B"
    # Three creatures shoulder to shoulder cover it: each edge line cuts one of them.
    wall = [mk_body("r2", 100, 0), mk_body("r3", 100, 19), mk_body("r4", 100, -19)]
    hidden = world([beacon("b1", 0, 0), *wall], [Obj("B", "block", 30.0, 150.0, 0.0)])
    assert sorted(locate(hidden, "b1", "B").obstructed_by) == ["r2", "r3", "r4"]


def test_an_object_beside_the_line_of_sight_does_not_obstruct_it() -> None:
    s = world([beacon("b1", 0, 0)], [Obj("Side", "block", 5.0, 45.0, 8.0), Obj("C", "cylinder", 5.0, 90.0, 0.0)])
    assert locate(s, "b1", "C").found


@settings(max_examples=25, deadline=None)
@given(st.randoms(use_true_random=False), st.integers(2, 14))
def test_line_of_sight_agrees_with_shapely(rnd: random.Random, n_objects: int) -> None:
    s = _random_world(rnd, 0, n_objects)
    s = world(
        [beacon("b1", 0.0, 0.0, radius=1.0, vision_range=1000.0)], [o for o in s.objects if math.hypot(o.x, o.y) > 20]
    )
    me = Point(0.0, 0.0)
    for target in s.objects:
        line = LineString([(0.0, 0.0), (target.x, target.y)])
        blockers: list[tuple[float, str]] = []
        for o in s.objects:
            if o.name == target.name:
                continue
            if o.shape == "cylinder":
                gap = line.distance(Point(o.x, o.y)) - o.size
                if abs(gap) < 1e-6:
                    return  # grazing a circle: too close to call with a polygonal circle
                if gap < 0:
                    blockers.append(
                        (me.distance(line.intersection(Point(o.x, o.y).buffer(o.size, quad_segs=256))), o.name)
                    )
            elif line.intersects(object_geometry(o)):
                blockers.append((me.distance(line.intersection(object_geometry(o))), o.name))
        got = locate(s, "b1", target.name)
        assert got.found == (not blockers)
        assert got.obstructed_by == [n for _, n in sorted(blockers)]


# ---------------------------------------------------------------- vision: identify


def test_identify_names_the_object_nearest_the_point() -> None:
    s = world([beacon("b1", 0, 0)], [Obj("A", "cylinder", 5.0, 100.0, 0.0), Obj("B", "block", 5.0, 100.0, 40.0)])
    assert identify_at(s, "b1", 101, 30) == VisionResult(request="identify", found=True, object="B", x=100, y=40)


def test_identify_finds_nothing_far_from_any_object() -> None:
    s = world([beacon("b1", 0, 0)], [Obj("A", "cylinder", 5.0, 100.0, 0.0)])
    assert identify_at(s, "b1", 100, 70) == VisionResult(
        request="identify", found=False, x=100, y=70, reason="not_found"
    )
    assert identify_at(s, "b1", 100, 60).found


def test_the_identify_search_radius_grows_with_the_largest_object() -> None:
    s = world([beacon("b1", 0, 0)], [Obj("A", "cylinder", 5.0, 100.0, 0.0), Obj("Big", "cylinder", 30.0, -200.0, 0.0)])
    assert identify_at(s, "b1", 100, 90).object == "A"


def test_identify_reports_what_blocks_the_view() -> None:
    s = world([beacon("b1", 0, 0)], [Obj("A", "cylinder", 5.0, 100.0, 0.0), Obj("W", "block", 6.0, 50.0, 0.0)])
    got = identify_at(s, "b1", 100, 5)
    assert (got.found, got.object, got.reason, got.obstructed_by, got.x, got.y) == (
        False,
        None,
        "obstructed",
        ["W"],
        100,
        5,
    )


def test_identify_respects_the_vision_range_and_motion() -> None:
    s = world([beacon("b1", 0, 0, vision_range=50.0)], [Obj("A", "cylinder", 5.0, 100.0, 0.0)])
    assert identify_at(s, "b1", 100, 0).reason == "out_of_range"
    s = world([beacon("b1", 0, 0, moved=True)], [Obj("A", "cylinder", 5.0, 100.0, 0.0)])
    assert identify_at(s, "b1", 100, 0).reason == "moving"
    assert identify_at(world([mk_body("r1", 0, 0)]), "r1", 100, 0).reason == "no_vision"


# ---------------------------------------------------------------- observations


def test_an_observation_carries_odometry_and_arm_state_in_wire_types() -> None:
    s = world([mk_body("r1", 10.6, -3.4, heading=359.7, speed=4.6, moved=True, arm_extended=True, arm_direction=90.2)])
    o = observe(s, "r1")
    assert (o.x, o.y, o.heading, o.speed) == (11, -3, 0, 5)
    assert (o.moved, o.arm_extended, o.arm_direction, o.holding) == (True, True, 90, None)
    assert o.proximity is None
    assert o.vision == []


def test_an_observation_includes_the_ring_for_retrievers_and_beacons_alike() -> None:
    s = world([mk_body("r1", 0, 0), beacon("b1", 25, 0)])
    assert observe(s, "r1").proximity == Ping(angle=0, distance=15)
    assert observe(s, "b1").proximity == Ping(angle=180, distance=15)


def test_an_observation_answers_vision_requests_in_order() -> None:
    s = world([beacon("b1", 0, 0)], [Obj("A", "cylinder", 5.0, 100.0, 0.0)])
    sense = [
        SenseRequest(request="identify", x=98, y=3),
        SenseRequest(request="locate", object="A"),
        SenseRequest(request="locate"),
        SenseRequest(request="smell"),
    ]
    vision = observe(s, "b1", sense).vision
    assert [(v.request, v.found, v.reason) for v in vision] == [
        ("identify", True, ""),
        ("locate", True, ""),
        ("locate", False, "not_found"),
        ("smell", False, "unknown_request"),
    ]


def test_an_observation_survives_a_validating_round_trip() -> None:
    s = world([mk_body("r1", 0, 0), beacon("b1", 0, 25)], [Obj("A", "cylinder", 5.0, 100.0, 0.0)])
    for name in ("r1", "b1"):
        obs = observe(s, name, [SenseRequest(request="locate", object="A")], run=ENV["run"], tick=ENV["tick"])
        assert msgspec.json.decode(msgspec.json.encode(obs), type=Observation) == obs


def test_an_unknown_creature_is_a_key_error() -> None:
    with pytest.raises(KeyError):
        observe(world([mk_body("r1", 0, 0)]), "r9")


def test_identify_at_skips_the_object_the_asker_says_is_not_it() -> None:
    objects = [Obj("Tow1", "cylinder", 10.0, 0.0, 0.0), Obj("Block2", "block", 10.0, 40.0, 0.0)]
    state = world([beacon("b1", 0, 200, radius=6.0, vision_range=500.0)], objects, radius=300.0)
    assert identify_at(state, "b1", 5, 0).object == "Tow1"
    assert identify_at(state, "b1", 5, 0, exclude="Tow1").object == "Block2"
