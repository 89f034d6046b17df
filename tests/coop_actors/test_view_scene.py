"""The live view's scene model: what a tick's picture holds, built from frames, rings and decisions (pure)."""

from __future__ import annotations

from typing import Any

from coop_actors.view.scene import (
    FADE,
    LOCATED_FADE,
    Episode,
    Flight,
    Member,
    Moment,
    Scan,
    Sensed,
    Status,
    build_scene,
    flight_of,
    fold_status,
    members_of,
    scans_of,
    sensed_of,
    visible_flights,
)
from protocol.messages import (
    BodyPose,
    Counters,
    Event,
    FaultItem,
    MsgId,
    ObjectPose,
    Observation,
    Ping,
    TowPing,
    VisionResult,
    WorldFrame,
)


def frame(tick: int = 10, events: list[Event] | None = None) -> WorldFrame:
    return WorldFrame(
        run="t1",
        sender="world",
        inc=0,
        seq=tick,
        tick=tick,
        radius=400,
        bodies=[
            BodyPose("b1", 300, 200, 0, 6, False, 0, None, True),
            BodyPose("r3", -100, -40, 90, 16, True, 45, "Cylinder1", True),
        ],
        objects=[
            ObjectPose("Cylinder1", "cylinder", 15, -80, -20, 0, "r3"),
            ObjectPose("Block2", "block", 24, -70, -92, 0, None),
        ],
        events=events or [],
        plans={"r3": "towing"},
    )


def ev(tick: int, kind: Any, creature: str, **kw: Any) -> Event:
    return Event(tick=tick, kind=kind, creature=creature, **kw)


def flight(sender: str, receiver: str, sent: int, due: tuple[int, ...], seq: int = 0) -> Flight:
    return Flight(f"{sender}.1.{seq}", "locate_req", sender, receiver, sent, due, "deliver" if due else "loss")


# ------------------------------------------------------------------ the status the events fold into


def test_a_help_episode_opens_on_the_request_is_claimed_and_closes_when_help_is_received() -> None:
    opened = fold_status(Status(), [ev(44, "help_requested", "r3", x=-78, y=-34)])
    assert opened.episodes == {"r3": Episode("r3", 44, -78, -34)}
    claimed = fold_status(opened, [ev(47, "help_claimed", "r2", other="r3"), ev(48, "help_claimed", "r1", other="r3")])
    assert claimed.episodes["r3"].helper == "r2" and claimed.episodes["r3"].claims == ("r2", "r1")
    assert fold_status(claimed, [ev(90, "help_received", "r3", helper="r2")]).episodes == {}


def test_a_helper_that_gives_up_hands_the_episode_to_the_next_claimer() -> None:
    st = fold_status(
        Status(),
        [
            ev(1, "help_requested", "r3", x=0, y=0),
            ev(2, "help_claimed", "r2", other="r3"),
            ev(2, "help_claimed", "r1", other="r3"),
            ev(9, "help_done", "r2", reason="stuck"),
        ],
    )
    assert st.episodes["r3"].helper == "r1" and st.episodes["r3"].claims == ("r1",)


def test_sleep_wake_death_and_restart_are_folded_in_their_order() -> None:
    st = fold_status(Status(), [ev(1, "slept", "r1"), ev(2, "died", "r2"), ev(3, "killed", "b1")])
    assert st.asleep == {"r1"} and st.gone == {"r2", "b1"}
    st = fold_status(st, [ev(4, "woke", "r1"), ev(5, "restarted", "b1")])
    assert st.asleep == frozenset() and st.gone == {"r2"}


def test_a_creature_that_dies_takes_its_open_help_episode_with_it() -> None:
    st = fold_status(Status(), [ev(1, "help_requested", "r3", x=0, y=0), ev(5, "died", "r3")])
    assert st.episodes == {}


def test_locate_answers_are_kept_for_three_fade_spans_after_the_newest() -> None:
    old = ev(1, "located", "r3", by="b1", object="Cylinder1", x=150, y=-40, hops=1)
    new = ev(1 + LOCATED_FADE + 1, "located", "r1", by="b2", object="Block2", x=1, y=2, hops=2)
    st = fold_status(Status(), [old, new])
    assert [(x.creature, x.by, x.hops) for x in st.located] == [("r1", "b2", 2)]


# ------------------------------------------------------------------ message lines and scans


def test_a_message_stays_visible_fade_ticks_after_its_last_delivery_or_after_its_send_if_dropped() -> None:
    late, dropped = flight("r3", "b1", 5, (7, 9)), flight("r3", "b2", 5, ())
    assert visible_flights([late, dropped], 4) == []  # not sent yet
    assert visible_flights([late, dropped], 5 + FADE) == [late, dropped]
    assert visible_flights([late, dropped], 5 + FADE + 1) == [late]
    assert visible_flights([late], 9 + FADE + 1) == []


def test_a_wire_decision_becomes_a_flight_named_by_its_message_id() -> None:
    f = flight_of("b1", FaultItem(MsgId("r3", 1, 4), "help_req", 44, [], "partition"))
    assert f == Flight("r3.1.4", "help_req", "r3", "b1", 44, (), "partition")
    assert f.last == 44


def test_rings_and_vision_answers_are_read_off_an_observation() -> None:
    o = Observation(
        run="t1",
        sender="world",
        inc=0,
        seq=11,
        tick=11,
        x=300,
        y=200,
        heading=0,
        speed=0,
        proximity=Ping(270, 19),
        tow_proximity=TowPing(90, 30, 180, 4),
        vision=[
            VisionResult("locate", True, "Cylinder1", 150, -40),
            VisionResult("locate", False, obstructed_by=["T4"]),
        ],
    )
    assert sensed_of(o) == Sensed(11, (270, 19), (90, 30, 180, 4))
    scans = scans_of(o, "b1")
    assert [(s.creature, s.found, s.object, s.x, s.y, s.obstructed_by) for s in scans] == [
        ("b1", True, "Cylinder1", 150, -40, ()),
        ("b1", False, None, 0, 0, ("T4",)),
    ]


# ------------------------------------------------------------------ the scene document


def test_the_scene_puts_rings_plans_counters_and_arms_on_their_creatures() -> None:
    m = Moment(
        frame=frame(),
        sensed={"r3": Sensed(11, (270, 19))},
        counters={"r3": Counters(rf_sent=4, rf_dropped=1)},
        plans={"b1": "idle"},
    )
    scene = build_scene(m, {"r3": Member("retriever", 40.0, 2.0), "b1": Member("beacon")})
    r3 = next(b for b in scene["bodies"] if b["name"] == "r3")
    assert r3["ring"] == {"angle": 270, "distance": 19} and r3["ring_range"] == 32.0
    assert r3["plan"] == "towing" and r3["holding"] == "Cylinder1" and r3["reach"] == 56.0
    assert r3["counters"]["rf_sent"] == 4 and r3["counters"]["rf_dropped"] == 1
    b1 = next(b for b in scene["bodies"] if b["name"] == "b1")
    assert b1["plan"] == "idle" and b1["kind"] == "beacon" and b1["ring"] is None and b1["counters"] == {}


def test_a_gone_creature_is_drawn_dead_and_an_asleep_one_says_so() -> None:
    st = fold_status(Status(), [ev(3, "died", "b1"), ev(4, "slept", "r3")])
    scene = build_scene(Moment(frame=frame(), status=st), {})
    alive = {b["name"]: (b["alive"], b["asleep"]) for b in scene["bodies"]}
    assert alive == {"b1": (False, False), "r3": (True, True)}


def test_blocks_and_triangles_carry_their_outline_and_cylinders_none() -> None:
    scene = build_scene(Moment(frame=frame()), {})
    outlines = {o["name"]: len(o["outline"]) for o in scene["objects"]}
    assert outlines == {"Cylinder1": 0, "Block2": 5}  # four corners, closed


def test_messages_carry_their_family_age_and_whether_they_were_dropped_or_overheard() -> None:
    flights = [flight("r3", "b1", 8, (9,), seq=1), flight("r3", "b2", 8, (), seq=1), flight("r3", "r1", 8, (12,))]
    m = Moment(frame=frame(10), flights=flights, addressees={"r3.1.1": "b1"})
    msgs = build_scene(m, {})["messages"]
    assert [(x["to"], x["family"], x["dropped"], x["overheard"], x["age"]) for x in msgs] == [
        ("r1", "locate", False, False, -2),  # still in flight: due at 12
        ("b1", "locate", False, False, 1),
        ("b2", "locate", True, True, 2),
    ]


def test_the_faults_panel_lists_only_what_was_not_a_plain_delivery() -> None:
    m = Moment(frame=frame(10), flights=[flight("r3", "b1", 9, (10,)), flight("r3", "b2", 9, ())])
    rows = build_scene(m, {})["faults"]
    assert [r["text"] for r in rows] == ["t=9 r3 -> b2 locate_req r3.1.0 loss (dropped)"]


def test_scans_older_than_the_fade_are_left_out_and_help_episodes_are_listed() -> None:
    old = Scan(10 - FADE - 1, "b1", "locate", True, "Cylinder1", 150, -40, "", ())
    new = Scan(9, "b1", "locate", False, None, 0, 0, "obstructed", ("Block2",))
    st = fold_status(Status(), [ev(8, "help_requested", "r3", x=-78, y=-34), ev(9, "help_claimed", "b1", other="r3")])
    scene = build_scene(Moment(frame=frame(10), scans=[old, new], status=st), {})
    assert [(s["age"], s["obstructed_by"]) for s in scene["scans"]] == [(1, ["Block2"])]
    assert scene["help"] == [{"requester": "r3", "helper": "b1", "claims": ["b1"], "x": -78, "y": -34, "since": 8}]


def test_members_come_from_a_scenarios_creatures() -> None:
    sc = {"creatures": [{"name": "r1", "kind": "retriever", "arm_length": 40, "range_factor": 3}, {"kind": "x"}]}
    assert members_of(sc) == {"r1": Member("retriever", 40.0, 3.0)}
    assert members_of({}) == {}


def test_the_layout_is_the_scenario_at_its_start_before_any_tick() -> None:
    from coop_actors.scenarios import resolve_scenario
    from coop_actors.view.scene import layout_scene

    sc = resolve_scenario("paper")
    doc = layout_scene("paper-1-abcdef", sc)
    assert doc["tick"] is None and doc["radius"] == sc.radius
    assert {b["name"]: (b["x"], b["y"], b["kind"]) for b in doc["bodies"]} == {
        c.name: (c.x, c.y, c.kind) for c in sc.creatures
    }
    assert sorted(o["name"] for o in doc["objects"]) == sorted(o.name for o in sc.objects)
    assert doc["messages"] == [] and doc["help"] == [] and doc["trails"] == {}


def test_a_label_goes_to_the_first_spot_beside_its_body_that_covers_no_other_label() -> None:
    from coop_actors.view.legend import label_spots, place_label

    placed: list[tuple[float, float, float, float]] = []
    rects = []
    for _ in range(4):  # four creatures on one spot: r3 on Triangle4 with its helpers
        r = place_label(label_spots(100, 100, 8, 20, 12), 20, 12, placed)
        placed.append(r)
        rects.append(r)
    assert len(set(rects)) == 4
    for i, a in enumerate(rects):
        for b in rects[i + 1 :]:
            assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)
    assert rects[0] == (111, 77, 131, 89)  # the first spot: above right, GAP from the disc


def test_with_every_spot_taken_a_label_keeps_the_first() -> None:
    from coop_actors.view.legend import label_spots, place_label

    spots = label_spots(0, 0, 5, 10, 10)
    everything = [(-1000.0, -1000.0, 1000.0, 1000.0)]
    assert place_label(spots, 10, 10, everything) == (spots[0][0], spots[0][1] - 10, spots[0][0] + 10, spots[0][1])


def test_a_planned_path_is_drawn_until_a_new_plan_no_way_or_the_errands_end_replaces_it() -> None:
    st = fold_status(Status(), [ev(5, "path_planned", "r3", x=200, y=0, path=[(100, 40), (200, 0)])])
    assert build_scene(Moment(frame=frame(6), status=st), {})["paths"] == [
        {"creature": "r3", "points": [[100, 40], [200, 0]]}
    ]
    replanned = fold_status(st, [ev(9, "path_planned", "r3", x=200, y=0, path=[(90, -40), (200, 0)])])
    assert replanned.paths == {"r3": ((90, -40), (200, 0))}
    assert fold_status(replanned, [ev(12, "path_planned", "r3", x=200, y=0, path=[], reason="no_path")]).paths == {}
    assert fold_status(replanned, [ev(30, "task_done", "r3")]).paths == {}
