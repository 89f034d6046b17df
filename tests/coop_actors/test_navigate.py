"""Map-guided navigation: paths round the known obstacles, never through one; the reactive way when none is known."""

from __future__ import annotations

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from coop_actors.behaviours import Memory, Persona
from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Entry, Nav
from coop_actors.behaviours.navigate import Disc, blocked, plan_path, waypoint
from protocol.messages import Observation

discs = st.lists(
    st.tuples(st.integers(-150, 150), st.integers(-150, 150), st.integers(8, 40)).map(
        lambda t: (float(t[0]), float(t[1]), float(t[2]))
    ),
    max_size=10,
)


def _clear_of(p: tuple[int, int], ds: list[Disc]) -> bool:
    return all(math.hypot(p[0] - x, p[1] - y) > r + 1 for x, y, r in ds)


points = st.tuples(st.integers(-200, 200), st.integers(-200, 200))


@settings(max_examples=200, deadline=None)
@given(discs, points, points)
def test_a_planned_path_never_enters_an_obstacle_and_ends_at_the_goal(
    ds: list[Disc], start: tuple[int, int], goal: tuple[int, int]
) -> None:
    if not (_clear_of(start, ds) and _clear_of(goal, ds)):
        return
    path, ops = plan_path(start, goal, ds)
    assert ops > 0
    if path is None:
        return
    assert path[-1] == goal
    # Corners are rounded to whole units on the wire: a leg may graze a disc by that much, never more.
    legs = list(zip([start, *path[:-1]], path, strict=True))
    assert not any(blocked(a, b, ds, slack=1.5) for a, b in legs)


def test_a_clear_way_is_one_leg_and_a_wall_is_gone_round() -> None:
    assert plan_path((0, 0), (100, 0), [])[0] == [(100, 0)]
    path, _ = plan_path((0, 0), (200, 0), [(100.0, 0.0, 30.0)])
    assert path is not None and len(path) > 1 and path[-1] == (200, 0)
    assert all(abs(y) >= 25 for _, y in path[:-1])  # each corner stands off the disc's side


def test_a_goal_walled_in_has_no_path() -> None:
    ring = [(100 + 40 * math.cos(a / 8 * math.tau), 40 * math.sin(a / 8 * math.tau), 20.0) for a in range(8)]
    path, _ = plan_path((0, 0), (100, 0), ring)
    assert path is None


def _ctx(entries: list[Entry], ops: int = 100_000) -> Ctx:
    p = Persona(run="t", name="r1", kind="retriever", inc=1, seed=1, radius=10.0, navigation="map")
    o = Observation(run="t", sender="world", inc=0, seq=5, tick=5, x=0, y=0, heading=0, speed=0)
    return Ctx(o, ["r1"], Memory(nav=Nav(entries=entries)), p, ops)


def test_waypoint_heads_for_a_corner_round_a_known_obstacle_and_says_so() -> None:
    ctx = _ctx([Entry("Block2", 100, 0, 20, 1, "b1")])
    w = waypoint(ctx, (200, 0))
    assert w != (200, 0) and abs(w[1]) > 20
    (e,) = ctx.events
    assert e.kind == "path_planned" and e.reason == "ok" and e.path is not None and e.path[-1] == (200, 0)
    assert ctx.mem.nav is not None and ctx.mem.nav.goal == (200, 0)


def test_waypoint_goes_straight_when_the_map_knows_nothing_in_the_way_or_the_ops_do_not_allow_a_plan() -> None:
    assert waypoint(_ctx([Entry("Block2", 100, 90, 20, 1, "b1")]), (200, 0)) == (200, 0)
    starved = _ctx([Entry("Block2", 100, 0, 20, 1, "b1")], ops=10)
    assert waypoint(starved, (200, 0)) == (200, 0) and starved.events == [] and starved.cut


def test_a_paper_co_op_creature_ignores_the_map() -> None:
    ctx = _ctx([Entry("Block2", 100, 0, 20, 1, "b1")])
    ctx.p = Persona(run="t", name="r1", kind="retriever", inc=1, seed=1, radius=10.0)
    assert waypoint(ctx, (200, 0)) == (200, 0)
