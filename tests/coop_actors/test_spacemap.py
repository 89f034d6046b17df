"""A space map's merge rules: newer beats older, its own sensing wins, what moved frees the place it left."""

from __future__ import annotations

from typing import Any

from coop_actors.behaviours import Memory, Persona
from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Entry, Nav, trim_memory
from coop_actors.behaviours.spacemap import contradicts, feed_message, feed_ring, take
from coop_actors.behaviours.tunables import MAP_MAX
from protocol.messages import LocateReply, MapReport, MsgId, Observation, Ping

RUN = "t1"
P = Persona(run=RUN, name="r1", kind="retriever", inc=1, seed=7, radius=10.0, navigation="map", area=400.0)


def obs(tick: int, x: int = 0, y: int = 0, **kw: Any) -> Observation:
    return Observation(run=RUN, sender="world", inc=0, seq=tick, tick=tick, x=x, y=y, heading=0, speed=0, **kw)


def ping(angle: int, distance: int) -> Ping:
    return Ping(angle=angle, distance=distance)


def ctx_at(tick: int, memory: Memory | None = None, o: Observation | None = None) -> Ctx:
    return Ctx(o or obs(tick), ["r1", "r2", "b1"], memory or Memory(nav=Nav()), P, 100_000)


def reply(tick: int, obj: str, x: int, y: int, seq: int = 1, to: str = "r2") -> LocateReply:
    cause = MsgId("r2", 1, 0)
    return LocateReply(
        run=RUN, sender="b1", inc=1, seq=seq, tick=tick, to=to, cause=cause, found=True, object=obj, x=x, y=y, by="b1"
    )


def report(tick: int, seen: int, frm: tuple[int, int], to: tuple[int, int]) -> MapReport:
    return MapReport(
        run=RUN, sender="r2", inc=1, seq=9, tick=tick, object="Block2", from_x=frm[0], from_y=frm[1],
        to_x=to[0], to_y=to[1], what="moved", size=20, seen=seen,
    )  # fmt: skip


def entries(ctx: Ctx) -> dict[str | None, Entry]:
    assert ctx.mem.nav is not None
    return {e.name: e for e in ctx.mem.nav.entries}


def test_a_locate_answer_heard_puts_the_object_on_the_map_with_who_saw_it_and_the_message_it_came_from() -> None:
    ctx = ctx_at(10)
    feed_message(ctx, reply(9, "Block2", 100, 50))
    e = entries(ctx)["Block2"]
    assert (e.x, e.y, e.seen, e.by, e.src) == (100, 50, 9, "b1", MsgId("b1", 1, 1))
    assert [ev.kind for ev in ctx.events] == ["map_update"] and ctx.events[0].cause == MsgId("b1", 1, 1)


def test_newer_news_replaces_older_and_older_news_is_refused() -> None:
    ctx = ctx_at(20)
    feed_message(ctx, reply(15, "Block2", 100, 50, seq=1))
    feed_message(ctx, reply(12, "Block2", -40, 0, seq=2))  # older, come late
    assert (entries(ctx)["Block2"].x, entries(ctx)["Block2"].seen) == (100, 15)
    feed_message(ctx, reply(18, "Block2", 90, 60, seq=3))
    assert (entries(ctx)["Block2"].x, entries(ctx)["Block2"].seen) == (90, 18)


def test_at_the_same_tick_the_creatures_own_knowledge_wins_over_a_report() -> None:
    ctx = ctx_at(30)
    assert take(ctx, Entry("Block2", 10, 10, 20, 30, "r1"), "delivered")
    assert not take(ctx, Entry("Block2", 99, 99, 20, 30, "b1", MsgId("b1", 1, 4)), "located")
    assert entries(ctx)["Block2"].x == 10


def test_a_ring_that_reaches_past_an_entry_and_finds_nothing_leaves_a_tombstone_older_news_cannot_lift() -> None:
    ctx = ctx_at(40)
    feed_message(ctx, reply(35, "Block2", 12, 0))
    ctx = ctx_at(41, ctx.mem)  # the ring (reach 20) finds nothing 12 away, where the map has Block2
    feed_ring(ctx)
    assert entries(ctx)["Block2"].gone and entries(ctx)["Block2"].seen == 41
    assert [e.reason for e in ctx.events if e.kind == "map_forget"] == ["contradicted"]
    feed_message(ctx, reply(38, "Block2", 12, 0, seq=2))  # the same claim, older than what the ring said
    assert entries(ctx)["Block2"].gone
    feed_message(ctx, reply(45, "Block2", 12, 0, seq=3))  # news after the ring's: the object is back
    assert not entries(ctx)["Block2"].gone


def test_a_ring_return_nearer_than_an_entry_does_not_contradict_it_and_the_tow_is_never_contradicted() -> None:
    e = Entry("Block2", 15, 0, 20, 1, "b1")
    assert not contradicts((0, 0), 20.0, ping(0, 8), e)  # something nearer hides it
    assert contradicts((0, 0), 20.0, ping(180, 18), e)  # the ring's nearest return is farther than its centre
    ctx = ctx_at(50, Memory(nav=Nav(entries=[e])), obs(50, holding="Block2"))
    feed_ring(ctx)
    assert not entries(ctx)["Block2"].gone


def test_a_ring_return_adds_one_unnamed_obstacle_beyond_the_surface_it_hit_and_a_second_return_refreshes_it() -> None:
    ctx = ctx_at(60, o=obs(60, proximity=ping(0, 15)))
    feed_ring(ctx)
    (e,) = ctx.mem.nav.entries if ctx.mem.nav else []
    assert e.name is None and (e.x, e.y) == (27, 0) and e.src is None
    ctx = ctx_at(61, ctx.mem, obs(61, x=1, proximity=ping(0, 15)))
    feed_ring(ctx)
    assert len(ctx.mem.nav.entries if ctx.mem.nav else []) == 1 and ctx.events == []


def test_a_named_entry_absorbs_the_unnamed_returns_around_it() -> None:
    unnamed = Entry(None, 100, 0, 12, 5, "r1")
    ctx = ctx_at(70, Memory(nav=Nav(entries=[unnamed])))
    feed_message(ctx, reply(69, "Block2", 104, 3))
    assert set(entries(ctx)) == {"Block2"}
    assert [(e.kind, e.reason) for e in ctx.events] == [("map_forget", "identified"), ("map_update", "located")]


def test_a_report_of_what_moved_frees_the_place_it_left_of_older_returns() -> None:
    there = Entry(None, -50, 0, 12, 10, "r1")
    ctx = ctx_at(80, Memory(nav=Nav(entries=[there])))
    feed_message(ctx, report(80, 79, (-50, 0), (200, 200)))
    assert set(entries(ctx)) == {"Block2"} and (entries(ctx)["Block2"].x, entries(ctx)["Block2"].y) == (200, 200)


def test_letting_go_of_a_tow_puts_it_where_it_lies_and_broadcasts_from_where_to_where() -> None:
    ctx = ctx_at(90, Memory(nav=Nav()), obs(90, holding="Block2"))
    feed_ring(ctx)  # grasped: the map follows the arm
    ctx = ctx_at(91, ctx.mem, obs(91, x=100))
    feed_ring(ctx)
    (msg,) = ctx.rf
    assert isinstance(msg, MapReport) and msg.object == "Block2" and (msg.to_x, msg.seen) == (100, 91)
    assert entries(ctx)["Block2"].x == 100


def test_a_full_map_forgets_its_oldest_unnamed_return_first_and_says_so() -> None:
    full = [Entry(None, 10 * i, 300, 12, i, "r1") for i in range(MAP_MAX)]
    ctx = ctx_at(100, Memory(nav=Nav(entries=full)))
    take(ctx, Entry("Block2", -200, -200, 20, 100, "b1", MsgId("b1", 1, 2)), "located")
    nav = ctx.mem.nav
    assert nav is not None and len(nav.entries) == MAP_MAX and (0, 300) not in {(e.x, e.y) for e in nav.entries}
    assert (ctx.events[0].kind, ctx.events[0].reason) == ("map_forget", "full")


def test_a_memory_over_its_budget_drops_the_maps_older_half_and_its_path() -> None:
    nav = Nav(entries=[Entry(None, i, 0, 12, i, "r1") for i in range(10)], path=[(5, 5)], goal=(9, 9))
    trimmed = trim_memory(Memory(nav=nav))
    assert trimmed.nav is not None and [e.seen for e in trimmed.nav.entries] == [5, 6, 7, 8, 9]
    assert trimmed.nav.path == [] and trimmed.nav.goal is None


def test_an_unnamed_return_the_ring_now_reaches_past_and_finds_nothing_is_forgotten() -> None:
    ctx = ctx_at(110, Memory(nav=Nav(entries=[Entry(None, 10, 5, 12, 100, "r1")])))
    feed_ring(ctx)  # nothing in the arm, nothing in the ring
    assert entries(ctx) == {} and [(e.kind, e.reason) for e in ctx.events] == [("map_forget", "contradicted")]
