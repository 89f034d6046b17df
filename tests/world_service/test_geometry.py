"""Shapes, cc-radii and the penetration tests physics relies on."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Point

from world_service.geometry import (
    SPATIAL_FROM,
    Footprint,
    area_excess,
    cc_radius,
    circle_inside_area,
    circle_overlaps_object,
    circles_overlap,
    distance_to_object,
    gap_to_object,
    near_pairs,
    object_footprint,
    object_geometry,
    penetration,
    point_polygon_signed_distance,
    translated,
    vertices,
)
from world_service.state import Obj


def test_a_block_has_four_corners_on_its_circumscribing_circle() -> None:
    corners = vertices("block", 10.0, 5.0, -3.0, 30.0)
    assert len(corners) == 4
    for x, y in corners:
        assert math.hypot(x - 5.0, y + 3.0) == pytest.approx(10.0 * math.sqrt(2.0))


def test_a_block_of_half_side_10_is_20_wide() -> None:
    geom = object_geometry(Obj("B", "block", 10.0, 0.0, 0.0))
    assert geom.bounds == pytest.approx((-10.0, -10.0, 10.0, 10.0))
    assert geom.area == pytest.approx(400.0)


def test_a_triangle_is_equilateral_with_a_corner_along_its_heading() -> None:
    corners = vertices("triangle", 12.0, 0.0, 0.0, 90.0)
    assert corners[0] == pytest.approx((0.0, 12.0))
    sides = [math.dist(corners[i], corners[(i + 1) % 3]) for i in range(3)]
    assert sides == pytest.approx([12.0 * math.sqrt(3.0)] * 3)


def test_the_cc_radius_is_the_radius_of_the_circumscribing_circle() -> None:
    assert cc_radius(Obj("C", "cylinder", 7.0, 0.0, 0.0)) == 7.0
    assert cc_radius(Obj("B", "block", 7.0, 0.0, 0.0)) == pytest.approx(7.0 * math.sqrt(2.0))
    assert cc_radius(Obj("T", "triangle", 7.0, 0.0, 0.0)) == 7.0


def test_a_cylinder_geometry_is_a_fine_polygon_of_its_radius() -> None:
    geom = object_geometry(Obj("C", "cylinder", 10.0, 3.0, 4.0))
    assert geom.area == pytest.approx(math.pi * 100.0, rel=1e-3)


def test_geometries_are_shared_between_objects_in_the_same_pose() -> None:
    a = Obj("A", "triangle", 9.0, 1.0, 2.0, 15.0)
    b = Obj("B", "triangle", 9.0, 1.0, 2.0, 15.0)
    assert object_geometry(a) is object_geometry(b)


def test_touching_circles_do_not_interpenetrate() -> None:
    assert not circles_overlap(0.0, 0.0, 5.0, 10.0, 0.0, 5.0)
    assert circles_overlap(0.0, 0.0, 5.0, 9.9, 0.0, 5.0)


def test_a_circle_touching_a_block_face_does_not_overlap_it() -> None:
    block = Obj("B", "block", 10.0, 0.0, 0.0)
    assert not circle_overlaps_object(15.0, 0.0, 5.0, block)
    assert circle_overlaps_object(14.9, 0.0, 5.0, block)


def test_a_circle_inside_a_block_overlaps_it() -> None:
    assert circle_overlaps_object(1.0, 1.0, 2.0, Obj("B", "block", 10.0, 0.0, 0.0))


def test_a_circle_near_a_block_corner_is_clear_of_it() -> None:
    # Beyond the corner (10, 10) along the diagonal, a radius-2 circle at distance 3 does not touch it.
    d = 10.0 + 3.0 / math.sqrt(2.0)
    assert not circle_overlaps_object(d, d, 2.0, Obj("B", "block", 10.0, 0.0, 0.0))


def test_the_signed_distance_is_negative_inside_a_polygon() -> None:
    square = vertices("block", 10.0, 0.0, 0.0, 0.0)
    assert point_polygon_signed_distance(0.0, 4.0, square) == pytest.approx(-6.0)
    assert point_polygon_signed_distance(13.0, 14.0, square) == pytest.approx(5.0)


def test_a_circle_inside_the_area_may_touch_its_edge() -> None:
    assert circle_inside_area(90.0, 0.0, 10.0, 100.0)
    assert not circle_inside_area(90.5, 0.0, 10.0, 100.0)


def test_a_polygon_pokes_out_of_the_area_by_its_farthest_corner() -> None:
    fp = object_footprint(Obj("B", "block", 10.0, 80.0, 0.0))
    assert area_excess(fp, 100.0) == pytest.approx(math.hypot(90.0, 10.0) - 100.0)


def test_the_distance_to_an_object_is_zero_inside_it() -> None:
    tri = Obj("T", "triangle", 10.0, 0.0, 0.0)
    assert distance_to_object(0.0, 0.0, tri) == 0.0
    assert distance_to_object(30.0, 0.0, tri) == pytest.approx(20.0)
    assert distance_to_object(30.0, 0.0, Obj("C", "cylinder", 10.0, 0.0, 0.0)) == pytest.approx(20.0)


def test_the_gap_is_measured_from_the_body_perimeter() -> None:
    assert gap_to_object(30.0, 0.0, 10.0, Obj("B", "block", 10.0, 0.0, 0.0)) == pytest.approx(10.0)
    assert gap_to_object(30.0, 0.0, 10.0, Obj("C", "cylinder", 5.0, 0.0, 0.0)) == pytest.approx(15.0)


def test_a_translated_footprint_moves_its_corners_too() -> None:
    fp = translated(object_footprint(Obj("T", "triangle", 5.0, 0.0, 0.0)), 3.0, -1.0)
    assert fp.x == 3.0 and fp.y == -1.0
    assert fp.verts[0] == pytest.approx((8.0, -1.0))


_shapes = st.sampled_from(["cylinder", "block", "triangle"])
_coord = st.floats(-30.0, 30.0)


@settings(max_examples=60, deadline=None)
@given(
    _shapes, st.floats(2.0, 12.0), _coord, _coord, st.floats(0.0, 359.0), _shapes, st.floats(2.0, 12.0), _coord, _coord
)
def test_penetration_agrees_with_shapely_on_whether_two_shapes_overlap(
    sa: str, za: float, xa: float, ya: float, ha: float, sb: str, zb: float, xb: float, yb: float
) -> None:
    a = Obj("A", sa, za, xa, ya, ha)  # type: ignore[arg-type]
    b = Obj("B", sb, zb, xb, yb)  # type: ignore[arg-type]
    depth = penetration(object_footprint(a), object_footprint(b))
    ga = Point(xa, ya).buffer(za, quad_segs=256) if sa == "cylinder" else object_geometry(a)
    gb = Point(xb, yb).buffer(zb, quad_segs=256) if sb == "cylinder" else object_geometry(b)
    if abs(depth) < 1e-2:
        return  # too close to contact for a polygonal circle to settle it
    assert (depth > 0) == (ga.intersection(gb).area > 1e-9)
    if depth < 0:
        assert ga.distance(gb) > 0.0


def test_penetration_of_two_circles_is_their_overlap() -> None:
    assert penetration(Footprint(0.0, 0.0, 5.0), Footprint(8.0, 0.0, 5.0)) == pytest.approx(2.0)
    assert penetration(Footprint(0.0, 0.0, 5.0), Footprint(12.0, 0.0, 5.0)) == pytest.approx(-2.0)


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-500, 500), st.floats(-500, 500)), min_size=0, max_size=150),
    st.floats(0.0, 120.0),
)
def test_the_spatial_index_finds_every_pair_within_the_bound_in_pair_order(
    points: list[tuple[float, float]], bound: float
) -> None:
    xy = np.array(points, dtype=np.float64).reshape(-1, 2)
    ii, jj = near_pairs(xy, bound)
    found = list(zip(ii.tolist(), jj.tolist(), strict=True))
    assert found == sorted(found) and all(i < j for i, j in found)
    n = len(points)
    within = {(i, j) for i in range(n) for j in range(i + 1, n) if math.hypot(*(xy[i] - xy[j])) <= bound}
    assert within <= set(found)
    if n >= SPATIAL_FROM:  # the index, not every pair: what it returns beyond the bound is only float slack
        assert all(math.hypot(*(xy[i] - xy[j])) <= bound * (1 + 1e-6) + 1e-6 for i, j in found)
