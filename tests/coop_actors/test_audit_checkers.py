"""The ground-truth checkers on small hand-made transcripts: what each calls a violation, and what it lets pass."""

from __future__ import annotations

from typing import Any

import msgspec

from coop_actors.audit import CHECKERS, Transcript
from coop_actors.audit.radio import check_duplicates, check_help, check_incarnations, check_locate
from coop_actors.audit.run import check_ledger, check_lockstep
from coop_actors.audit.world import check_objects
from protocol.messages import (
    Act,
    BodyPose,
    Chirp,
    Counters,
    Event,
    HelpClaim,
    HelpConfirm,
    HelpProgress,
    LocateReply,
    LocateRequest,
    MsgId,
    ObjectPose,
    WorldFrame,
)
from protocol.scenario import parse_scenario

SC = parse_scenario(
    {
        "name": "t",
        "radius": 300,
        "creatures": [
            {"name": "b1", "kind": "beacon", "x": 100, "y": 0, "radius": 6, "vision_range": 700},
            {"name": "r1", "kind": "retriever", "x": 0, "y": 0},
            {"name": "r2", "kind": "retriever", "x": 0, "y": 50},
            {"name": "r3", "kind": "retriever", "x": 0, "y": -50},
        ],
    }
)


def env(sender: str, seq: int, tick: int, inc: int = 1) -> dict[str, Any]:
    return {"run": "t", "sender": sender, "inc": inc, "seq": seq, "tick": tick}


def tr_with(*msgs: Any) -> Transcript:
    tr = Transcript(SC, 1)
    tr.rf.extend(msgs)
    return tr


def act(sender: str, tick: int, delivered: list[MsgId] = (), missing: int = 0, inc: int = 1) -> Act:  # type: ignore[assignment]
    return Act(**env(sender, tick, tick, inc), delivered=list(delivered), counters=Counters(rf_missing=missing))


def test_every_checker_has_a_name_and_a_one_line_statement() -> None:
    assert [c.name for c in CHECKERS] == [
        "help",
        "locate",
        "tasks",
        "duplicates",
        "incarnations",
        "sensing",
        "objects",
        "lockstep",
        "rf_ledger",
        "robot_ledger",
        "vision",
        "tow",
        "late_acts",
        "power",
        "handover",
        "map_provenance",
        "map_order",
        "map_ring",
        "map_paths",
    ]
    assert all(c.statement and "\n" not in c.statement for c in CHECKERS)


def test_a_requester_that_confirms_two_helpers_for_one_episode_is_a_help_violation() -> None:
    tr = tr_with(
        HelpConfirm(**env("r1", 3, 10), helper="r2", episode=1, cause=MsgId("r2", 1, 1)),
        HelpConfirm(**env("r1", 4, 11), helper="r3", episode=1, cause=MsgId("r3", 1, 1)),
    )
    [v] = check_help(tr)
    assert (v.tick, v.creatures, v.messages) == (11, ["r1", "r2", "r3"], [MsgId("r1", 1, 3), MsgId("r1", 1, 4)])


def test_a_helper_working_for_an_episode_its_requester_confirmed_to_another_is_a_help_violation() -> None:
    tr = tr_with(
        HelpConfirm(**env("r1", 3, 10), helper="r2", episode=1, cause=MsgId("r2", 1, 1)),
        HelpProgress(**env("r2", 2, 20), to="r1", episode=1),
        HelpProgress(**env("r3", 2, 21), to="r1", episode=1),
    )
    [v] = check_help(tr)
    assert v.tick == 21 and "confirmed r2" in v.detail


def test_a_retry_to_the_same_hop_after_its_timeout_is_no_loop_and_no_second_outstanding_forward() -> None:
    first = LocateRequest(**env("r1", 1, 10), to="b1", origin="r1", object="A", visited=["r1"])
    retry = LocateRequest(**env("r1", 2, 14), to="b1", origin="r1", object="A", visited=["r1"], cause=MsgId("r1", 1, 1))
    assert check_locate(tr_with(first, retry), hop_timeout=4) == []
    assert len(check_locate(tr_with(first, retry), hop_timeout=5)) == 1


def test_a_request_passed_back_to_a_creature_already_on_its_thread_is_a_locate_loop() -> None:
    root = LocateRequest(**env("r1", 1, 10), to="r2", origin="r1", object="A", visited=["r1"])
    back = LocateRequest(
        **env("r2", 1, 11), to="r1", origin="r1", object="A", visited=["r1", "r2"], cause=MsgId("r1", 1, 1)
    )
    [v] = check_locate(tr_with(root, back), hop_timeout=4)
    assert v.creatures == ["r1", "r2", "r1"] and "r2 passed a locate request back to r1" in v.detail


def test_an_answer_to_anyone_but_the_asker_is_off_the_thread() -> None:
    fwd = LocateRequest(
        **env("r2", 1, 11), to="b1", origin="r1", object="A", visited=["r1", "r2"], cause=MsgId("r1", 1, 1)
    )
    reply = LocateReply(**env("b1", 1, 12), to="r1", cause=MsgId("r2", 1, 1), found=True, object="A")
    [v] = check_locate(tr_with(fwd, reply), hop_timeout=4)
    assert "off the thread" in v.detail


def test_a_request_handed_over_twice_and_answered_twice_is_a_duplicate_effect() -> None:
    req = LocateRequest(**env("r1", 1, 10), to="b1", origin="r1", object="A")
    replies = [LocateReply(**env("b1", s, 12), to="r1", cause=MsgId("r1", 1, 1), found=True) for s in (1, 2)]
    tr = tr_with(req, *replies)
    tr.add_act(act("b1", 11, [MsgId("r1", 1, 1)]))
    tr.add_act(act("b1", 12, [MsgId("r1", 1, 1)]))
    [v] = check_duplicates(tr)
    assert v.creatures == ["b1"] and v.messages[0] == MsgId("r1", 1, 1)


def _claim(seq: int, tick: int) -> HelpClaim:
    return HelpClaim(**env("r2", seq, tick), to="r1", episode=1, cause=MsgId("r1", 1, 1))


def _confirm(seq: int, tick: int) -> HelpConfirm:
    return HelpConfirm(**env("r1", seq, tick), helper="r2", episode=1, cause=MsgId("r2", 1, 1))


def test_a_claim_handed_over_twice_and_confirmed_twice_is_a_duplicate_effect() -> None:
    tr = tr_with(_claim(1, 10), _confirm(2, 11), _confirm(3, 11))
    tr.add_act(act("r1", 11, [MsgId("r2", 1, 1), MsgId("r2", 1, 1)]))
    [v] = check_duplicates(tr)
    assert (v.tick, v.creatures) == (11, ["r1"]) and "2 x confirm of episode 1 from 1 message(s)" in v.detail
    assert v.messages == [MsgId("r2", 1, 1), MsgId("r1", 1, 2), MsgId("r1", 1, 3)]


def test_a_claim_and_its_re_send_confirmed_once_each_are_no_duplicate_even_with_a_copy_of_each() -> None:
    tr = tr_with(_claim(1, 10), _confirm(2, 11), _claim(2, 18), _confirm(3, 19))
    tr.add_act(act("r1", 11, [MsgId("r2", 1, 1), MsgId("r2", 1, 1)]))
    tr.add_act(act("r1", 19, [MsgId("r2", 1, 2), MsgId("r2", 1, 2)]))
    assert check_duplicates(tr) == []


def test_a_confirm_handed_over_twice_that_starts_two_helps_is_a_duplicate_effect() -> None:
    tr = tr_with(_confirm(2, 11))
    claimed = Event(tick=12, kind="help_claimed", creature="r2", other="r1")
    for t in (12, 13):
        tr.add_act(msgspec.structs.replace(act("r2", t, [MsgId("r1", 1, 2)]), events=[claimed]))
    [v] = check_duplicates(tr)
    assert v.tick == 13 and "2 x help of r1 from 1 message(s)" in v.detail


def test_a_request_forwarded_twice_to_one_hop_after_two_copies_is_a_duplicate_and_to_two_hops_is_not() -> None:
    asked = MsgId("r1", 1, 1)
    fwd = [
        LocateRequest(**env("r2", s, 12), to=to, origin="r1", object="A", visited=["r1", "r2"], cause=asked)
        for s, to in ((1, "b1"), (2, "b1"), (3, "r3"))
    ]
    tr = tr_with(LocateRequest(**env("r1", 1, 10), to="r2", origin="r1", object="A"), *fwd)
    tr.add_act(act("r2", 11, [asked, asked]))
    [v] = check_duplicates(tr)
    assert "2 x forward of r1.1.1 to b1" in v.detail
    assert v.messages == [asked, MsgId("r2", 1, 1), MsgId("r2", 1, 2)]


def test_answering_a_dead_incarnation_after_its_restart_is_an_incarnation_violation_and_before_is_not() -> None:
    req = LocateRequest(**env("r1", 1, 10), to="b1", origin="r1", object="A")
    early = LocateReply(**env("b1", 1, 12), to="r1", cause=MsgId("r1", 1, 1), found=True)
    late = LocateReply(**env("b1", 2, 40), to="r1", cause=MsgId("r1", 1, 1), found=True)
    tr = tr_with(req, early, late)
    tr.restarts[("r1", 2)] = 30
    [v] = check_incarnations(tr)
    assert v.tick == 40 and v.messages == [MsgId("b1", 1, 2), MsgId("r1", 1, 1)]


def test_acting_with_manifest_messages_missing_is_a_lockstep_violation_once_per_tick_it_happened() -> None:
    tr = tr_with()
    for t, missing in ((1, 0), (2, 2), (3, 2), (4, 3)):
        tr.add_act(act("r1", t, missing=missing))
    assert [v.tick for v in check_lockstep(tr)] == [2, 4]


def test_a_copy_handed_over_late_breaks_a_lockstep_runs_ledger_and_a_realtime_one_only_if_nobody_waited() -> None:
    def run(wall_clock: bool, gave_up: bool = True) -> list[str]:
        tr = tr_with(Chirp(**env("r1", 0, 1), x=0, y=0))
        tr.wall_clock = wall_clock
        for t in (1, 2, 3, 4):
            tr.add_act(act("r1", t))
            # r2 acts on tick 2, when the chirp was due, having given up waiting for it (its rf_missing grows).
            missing = 1 if gave_up and t >= 2 else 0
            tr.add_act(act("r2", t, [MsgId("r1", 1, 0)] if t == 4 else [], missing=missing))
        tr.frames.update(
            {t: WorldFrame(**env("world", t, t), radius=300, acted={"r1": t, "r2": t}) for t in (1, 2, 3, 4)}
        )
        return [f.detail for f in check_ledger(tr)]

    assert run(wall_clock=False) != [] and run(wall_clock=True) == []
    # A copy r2 was never waiting for, handed over late all the same, is the runtime's bug on a wall clock too.
    assert run(wall_clock=True, gave_up=False) == [
        "r1.1.0 delivered to r2 at 4, 2 ticks after it was owed at 2, though r2 gave up waiting for nothing"
        " since it was sent at 1 and its sender's act of that tick was on time"
    ]


def test_two_objects_overlapping_in_a_frame_are_reported_once_at_the_first_tick() -> None:
    tr = tr_with()
    for t in (5, 6):
        objects = [ObjectPose("A", "cylinder", 10, 0, 0, 0, None), ObjectPose("B", "cylinder", 10, 12, 0, 0, None)]
        bodies = [BodyPose("r1", 100, 100, 0, 10, False, 0, None, True)]
        tr.frames[t] = WorldFrame(**env("world", t, t), radius=300, bodies=bodies, objects=objects)
    [v] = check_objects(tr)
    assert (v.tick, v.detail) == (5, "A and B overlap")
