"""The ring's reading about a tow: what the tow is about to catch on, and which way it gets clear."""

from __future__ import annotations

import math

from helpers.world import mk_body, world

from protocol.messages import TowPing
from world_service.sensing import observe
from world_service.state import Body, Obj
from world_service.tow_ring import tow_proximity

TOW = Obj(name="Cyl1", shape="cylinder", size=15.0, x=30.0, y=0.0, held_by="r1")


def towing(**kw: object) -> Body:
    return mk_body("r1", 0.0, 0.0, **({"holding": "Cyl1", "arm_extended": True, "radius": 16.0} | kw))


def test_a_tow_with_nothing_near_it_reads_nothing() -> None:
    assert tow_proximity(world([towing()], [TOW]), "r1") is None


def test_a_block_corner_touching_the_tow_is_read_with_the_way_clear_of_it() -> None:
    # The block's corner (vertex at 45 degrees, half side 12) touches the tow's rim below and to its right.
    cx, cy = 30.0 + 15.0 * math.cos(math.radians(-45)), 15.0 * math.sin(math.radians(-45))
    block = Obj(name="Block2", shape="block", size=12.0, x=cx + 12.0, y=cy - 12.0)
    got = tow_proximity(world([towing()], [TOW, block]), "r1")
    assert got is not None
    assert got.gap == 0
    assert got.away == 135  # from the corner back to the tow's centre
    assert (got.angle, got.distance) == (round(math.degrees(math.atan2(cy, cx))) % 360, round(math.hypot(cx, cy)))


def test_the_holder_itself_is_no_obstruction_of_its_tow_but_another_creature_is() -> None:
    alone = world([towing()], [TOW])
    assert tow_proximity(alone, "r1") is None
    crowded = world([towing(), mk_body("r2", 30.0, 30.0)], [TOW])
    got = tow_proximity(crowded, "r1")
    assert got == TowPing(angle=34, distance=36, away=270, gap=5)  # r2's rim at (30, 20)


def test_a_tow_near_the_rim_reads_the_rim() -> None:
    s = world([towing()], [TOW], radius=50.0)
    got = tow_proximity(s, "r1")
    assert got is not None and got.gap == 5 and got.away == 180 and got.angle == 0


def test_only_a_creature_holding_something_gets_a_tow_reading() -> None:
    loose = Obj(name="Cyl1", shape="cylinder", size=15.0, x=30.0, y=0.0)
    free = world([mk_body("r1", 0.0, 0.0, radius=16.0), mk_body("r2", 30.0, 30.0)], [loose])
    assert observe(free, "r1").tow_proximity is None
    held = world([towing(), mk_body("r2", 30.0, 30.0)], [TOW])
    assert observe(held, "r1").tow_proximity is not None
