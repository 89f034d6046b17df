"""The RF medium's range: certain within, lost beyond, a rising loss between, walls on the line of sight."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from protocol.errors import ScenarioError
from protocol.faults import FaultPlan, decide
from protocol.messages import BodyPose, Link, ObjectPose
from protocol.notation import format_radio, parse_radio
from protocol.radio import Radio, edge_loss, frame_links, link_losses

LINEAR = Radio(range=400.0, certain=200.0)


def test_delivery_is_certain_within_the_certain_distance_and_impossible_at_the_range() -> None:
    assert edge_loss(LINEAR, 0.0) == edge_loss(LINEAR, 200.0) == 0.0
    assert edge_loss(LINEAR, 400.0) == edge_loss(LINEAR, 1e4) == 1.0


def test_the_linear_edge_loses_in_proportion_and_the_log_edge_loses_faster_near_in() -> None:
    assert edge_loss(LINEAR, 300.0) == pytest.approx(0.5)
    log = Radio(range=400.0, certain=100.0, model="log")
    assert edge_loss(log, 200.0) == pytest.approx(math.log(2) / math.log(4))
    assert edge_loss(log, 200.0) > edge_loss(Radio(range=400.0, certain=100.0), 200.0)


@given(st.floats(0.0, 2000.0), st.floats(0.0, 2000.0))
def test_the_loss_never_falls_with_distance(a: float, b: float) -> None:
    near, far = sorted((a, b))
    for model in ("linear", "log"):
        radio = Radio(range=800.0, certain=150.0, model=model)
        assert 0.0 <= edge_loss(radio, near) <= edge_loss(radio, far) <= 1.0


def test_without_a_range_every_creature_hears_every_other_for_certain() -> None:
    links = link_losses(Radio(), [("a", 0, 0), ("b", 5000, 0)])
    assert links == {"a": [Link("b", 0.0)], "b": [Link("a", 0.0)]}


def test_each_receiver_hears_only_senders_within_range_with_their_loss() -> None:
    bodies = [("a", 0, 0), ("b", 300, 0), ("c", 500, 0)]
    links = link_losses(LINEAR, bodies)
    assert links["a"] == [Link("b", pytest.approx(0.5))]  # c is 500 away: out of range
    assert links["b"] == [Link("a", pytest.approx(0.5)), Link("c", 0.0)]
    assert links["c"] == [Link("b", 0.0)]


def test_an_object_across_the_line_of_sight_loses_its_wall_loss_more_and_links_stay_symmetric() -> None:
    walled = Radio(range=400.0, certain=200.0, wall_loss=0.5)
    bodies = [BodyPose("a", 0, 0, 0, 10, False, 0, None, True), BodyPose("b", 100, 0, 0, 10, False, 0, None, True)]
    wall = [ObjectPose("W", "block", 10, 50, 5, 0, None)]
    links = frame_links(walled, bodies, wall)
    assert links["a"] == [Link("b", 0.5)] and links["b"] == [Link("a", 0.5)]
    assert frame_links(walled, bodies, [ObjectPose("W", "block", 10, 50, 60, 0, None)])["a"] == [Link("b", 0.0)]


@given(st.lists(st.tuples(st.integers(-900, 900), st.integers(-900, 900)), min_size=2, max_size=30))
def test_the_bucketed_search_finds_exactly_the_pairs_within_range_and_every_link_is_symmetric(
    points: list[tuple[int, int]],
) -> None:
    bodies = [(f"c{i}", x, y) for i, (x, y) in enumerate(points)]
    links = link_losses(LINEAR, bodies)
    for name, x, y in bodies:
        want = {o for o, ox, oy in bodies if o != name and math.hypot(ox - x, oy - y) < LINEAR.range}
        assert {link.sender for link in links[name]} == want
        for link in links[name]:
            assert Link(name, link.loss) in links[link.sender]


def test_a_dead_body_is_heard_by_nobody() -> None:
    dead = BodyPose("b", 100, 0, 0, 10, False, 0, None, False)
    links = frame_links(LINEAR, [BodyPose("a", 0, 0, 0, 10, False, 0, None, True), dead])
    assert links == {"a": []}


def test_the_injector_drops_out_of_range_at_once_and_draws_the_edge_from_its_own_hash() -> None:
    plan = FaultPlan(radio=LINEAR)
    assert decide(plan, 1, "chirp", "a", 1, 0, "b", 5, 1.0).cause == "out_of_range"
    causes = [decide(plan, 1, "chirp", "a", 1, seq, "b", 5, 0.5).cause for seq in range(400)]
    assert 150 < causes.count("range_loss") < 250 and set(causes) == {"range_loss", "deliver"}
    # The medium adds a draw of its own: with no range loss the decision is the one without a radio.
    assert all(
        decide(plan, 1, "chirp", "a", 1, s, "b", 5, 0.0) == decide(FaultPlan(), 1, "chirp", "a", 1, s, "b", 5)
        for s in range(50)
    )


def test_a_radio_spec_reads_back_as_written_and_bad_ones_say_why() -> None:
    r = parse_radio("500:150:log:walls=0.3")
    assert r == Radio(range=500.0, certain=150.0, model="log", wall_loss=0.3)
    assert parse_radio(format_radio(r)) == r
    assert parse_radio("400") == Radio(range=400.0)
    for bad, says in (("0", "outside"), ("400:500", "0..400"), ("400:x", "'x'"), ("400:walls=2", "outside 0..1")):
        with pytest.raises(ScenarioError, match=says):
            parse_radio(bad)
