"""The per-tick safety checks find what is wrong and only that."""

from __future__ import annotations

from helpers.world import mk_body, world
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.faults import FaultPlan, decide
from protocol.messages import MsgId
from world_service import checkers
from world_service.checkers import RfLedger, safety_violations
from world_service.state import Body, Obj, WorldState


def mk(name: str, x: float, y: float, r: float = 10.0, holding: str | None = None) -> Body:
    return mk_body(name, x, y, radius=r, arm_length=20.0, holding=holding)


def area(bodies: list[Body], objects: tuple[Obj, ...] | list[Obj] = ()) -> WorldState:
    """The checkers' work area: radius 100, at tick 7."""
    return world(bodies, objects, radius=100.0, tick=7)


def test_a_valid_world_has_no_violations() -> None:
    s = area([mk("a", 0, 0), mk("b", 25, 0)], [Obj("C", "cylinder", 5.0, -40.0, 0.0)])
    assert safety_violations(s) == []


def test_two_bodies_that_interpenetrate_are_named() -> None:
    [v] = safety_violations(area([mk("a", 0, 0), mk("b", 15, 0)]))
    assert (v.checker, v.tick, v.detail) == ("no_overlap", 7, "a and b interpenetrate")


def test_a_body_inside_an_object_it_does_not_hold_is_named() -> None:
    objects = [Obj("Block2", "block", 10.0, 12.0, 0.0)]
    [v] = safety_violations(area([mk("a", 0, 0)], objects))
    assert v.detail == "a interpenetrates Block2"
    assert (
        safety_violations(
            area([mk("a", 0, 0, holding="Block2")], [Obj("Block2", "block", 10.0, 12.0, 0.0, held_by="a")])
        )
        == []
    )


def test_a_body_leaving_the_work_area_is_named() -> None:
    [v] = safety_violations(area([mk("a", 95, 0)]))
    assert v.checker == "inside_area" and "a at (95.0, 0.0)" in v.detail


def test_an_object_held_by_two_creatures_is_named() -> None:
    s = area([mk("a", 0, 0, holding="C"), mk("b", 50, 0, holding="C")])
    assert [v.checker for v in safety_violations(s)] == ["one_holder"]


_coord = st.floats(-110.0, 110.0, allow_nan=False)
_bodies = st.lists(st.tuples(_coord, _coord, st.floats(3.0, 15.0), st.booleans()), min_size=1, max_size=12)
_objs = st.lists(
    st.tuples(st.sampled_from(["cylinder", "block", "triangle"]), st.floats(2.0, 20.0), _coord, _coord), max_size=20
)


@settings(max_examples=150, deadline=None)
@given(_bodies, _objs)
def test_plain_and_vectorised_checks_name_the_same_violations_in_the_same_order(
    bodies: list[tuple[float, float, float, bool]], objs: list[tuple[str, float, float, float]]
) -> None:
    state = area(
        [mk_body(f"c{i}", x, y, radius=r, alive=alive) for i, (x, y, r, alive) in enumerate(bodies)],
        [Obj(f"O{k}", shape, size, x, y) for k, (shape, size, x, y) in enumerate(objs)],
    )
    alive = [b for b in state.bodies if b.alive]
    if alive:
        assert checkers._scalar_violations(state, alive) == checkers._vector_violations(state, alive)


def test_the_ledger_passes_a_run_that_delivered_exactly_what_the_injector_decided() -> None:
    plan = FaultPlan(loss=0.3, latency=(1, 3), dup=0.3)
    ledger = RfLedger(plan, seed=4)
    for t in range(1, 40):
        for name in ("a", "b", "c"):
            delivered = []
            for seq in range(0, t - 1):
                for sender in ("a", "b", "c"):
                    if sender == name:
                        continue
                    d = decide(plan, 4, "chirp", sender, 1, seq, name, seq + 1)
                    delivered += [MsgId(sender, 1, seq)] * d.due.count(t)
            ledger.on_act(name, 1, t, delivered)
    for seq in range(0, 38):
        for sender in ("a", "b", "c"):
            ledger.on_sent(sender, 1, seq, "chirp", seq + 1)
    checked, violations = ledger.audit(39)
    assert checked > 0 and violations == []


def test_the_ledger_names_a_message_delivered_although_the_injector_dropped_it() -> None:
    plan = FaultPlan(loss=1.0)
    ledger = RfLedger(plan, seed=1)
    ledger.on_sent("a", 1, 0, "chirp", 1)
    ledger.on_act("b", 1, 1, [])
    ledger.on_act("b", 1, 2, [MsgId("a", 1, 0)])
    _, [v] = ledger.audit(5)
    assert v.checker == "rf_delivery" and "dropped by the injector (loss)" in v.detail


def test_the_ledger_names_a_message_that_was_due_but_never_delivered() -> None:
    ledger = RfLedger(FaultPlan(), seed=1)
    ledger.on_sent("a", 1, 0, "chirp", 1)
    for t in (1, 2, 3):
        ledger.on_act("b", 1, t, [])
    _, [v] = ledger.audit(3)
    assert v.tick == 2 and "never delivered" in v.detail


def test_the_ledger_names_a_duplicate_the_injector_did_not_make() -> None:
    ledger = RfLedger(FaultPlan(), seed=1)
    ledger.on_sent("a", 1, 0, "chirp", 1)
    ledger.on_act("b", 1, 1, [])
    ledger.on_act("b", 1, 2, [MsgId("a", 1, 0), MsgId("a", 1, 0)])
    _, [v] = ledger.audit(3)
    assert "delivered 2 times, due 1" in v.detail


def _late_run(late_ok: bool, acted: tuple[int, ...], at: int, gave_up: int | None = 2) -> tuple[list[str], RfLedger]:
    """a sends one message at tick 1 (due at 2); b acts at the ticks given and is handed it at `at`.

    b acts on tick `gave_up` without a message it waited for (its rf_missing grows there), or never with None.
    """
    ledger = RfLedger(FaultPlan(), seed=1, late_ok=late_ok)
    ledger.on_sent("a", 1, 0, "chirp", 1)
    ledger.on_act("a", 1, 1, [])  # the sender's act of the send tick, applied at its tick: the manifest names it
    for t in acted:
        missing = 1 if gave_up is not None and t >= gave_up else 0
        ledger.on_act("b", 1, t, [MsgId("a", 1, 0)] if t == at else [], missing)
    return [v.detail for v in ledger.audit(6)[1]], ledger


def test_on_a_wall_clock_a_message_handed_over_late_after_its_receiver_gave_up_waiting_is_late_not_wrong() -> None:
    violations, ledger = _late_run(late_ok=True, acted=(1, 2, 3, 4), at=4)
    assert violations == []
    (late,) = ledger.lates
    assert (late.msg, late.receiver, late.owed_at, late.delivered_at, late.gave_up_at) == ("a.1.0", "b", 2, 4, 2)
    assert "2 ticks late: b acted on tick 2 before it arrived" in late.detail
    # In lockstep the same delivery is a bug: the receiver acted at the due tick without it.
    assert _late_run(late_ok=False, acted=(1, 2, 3, 4), at=4)[0] == [
        "a.1.0 to b: never delivered",
        "a.1.0 delivered to b at 4 but due at [2]",
    ]


def test_on_a_wall_clock_a_late_copy_its_receiver_never_waited_for_is_a_violation() -> None:
    # b acted on ticks 2 and 3 missing nothing, so it held the message and did not hand it over: a runtime bug.
    violations, ledger = _late_run(late_ok=True, acted=(1, 2, 3, 4), at=4, gave_up=None)
    assert violations == [
        "a.1.0 delivered to b at 4, 2 ticks after it was owed at 2, though b gave up waiting for nothing"
        " since it was sent at 1 and its sender's act of that tick was on time"
    ]
    assert ledger.lates == []
    # Giving up on something only after the tick it was owed at does not explain it either.
    assert _late_run(late_ok=True, acted=(1, 2, 3, 4), at=4, gave_up=3)[0] != []


def test_on_a_wall_clock_a_copy_whose_senders_act_reached_the_world_late_is_late_not_wrong() -> None:
    # a's act of tick 1 (which counts the message) came after the world stepped tick 1: tick 2 did not name it,
    # so b acted on tick 2 without waiting for it, and had it at tick 3.
    ledger = RfLedger(FaultPlan(), seed=1, late_ok=True)
    ledger.on_sent("a", 1, 0, "chirp", 1)
    ledger.on_act("a", 1, 1, [], late=True)
    for t in (1, 2, 3):
        ledger.on_act("b", 1, t, [MsgId("a", 1, 0)] if t == 3 else [])
    assert ledger.audit(4)[1] == []
    (late,) = ledger.lates
    assert late.sender_late and late.gave_up_at == 0
    assert "its sender's act of the tick it was sent in did not reach the world in time" in late.detail


def test_on_a_wall_clock_a_copy_owed_at_its_receivers_last_act_may_never_come_if_the_machine_made_it_late() -> None:
    def run(sender_late: bool) -> tuple[list[str], RfLedger]:
        ledger = RfLedger(FaultPlan(), seed=1, late_ok=True)
        ledger.on_sent("a", 1, 0, "chirp", 1)
        ledger.on_act("a", 1, 1, [], late=sender_late)
        for t in (1, 2):  # b's act of tick 2 is its last: the run ended before it acted again
            ledger.on_act("b", 1, t, [])
        return [v.detail for v in ledger.audit(2)[1]], ledger

    violations, ledger = run(sender_late=True)
    assert violations == [] and [x.delivered_at for x in ledger.lates] == [None]
    assert "it acted no more before the run ended" in ledger.lates[0].detail
    # With nothing late about it, a copy owed at b's last act and never handed over was lost by the runtime.
    assert run(sender_late=False)[0] == ["a.1.0 to b: never delivered"]


def test_a_late_copy_names_the_ticks_its_receivers_loop_skipped() -> None:
    _, ledger = _late_run(late_ok=True, acted=(1, 4, 5), at=5, gave_up=4)
    (late,) = ledger.lates
    assert (late.owed_at, late.delivered_at, late.skipped) == (4, 5, 2)
    assert late.detail.endswith("its loop skipped 2 ticks")


def test_a_receiver_that_skipped_the_due_tick_is_owed_the_message_at_the_next_tick_it_acts() -> None:
    assert _late_run(late_ok=False, acted=(1, 3, 4), at=3)[0] == []
    assert _late_run(late_ok=False, acted=(1, 3, 4), at=4)[0] != []
    # Late is not never: a message never handed over is named on a wall clock too.
    assert _late_run(late_ok=True, acted=(1, 2, 3, 4), at=99)[0] == ["a.1.0 to b: never delivered"]


def _rejoined_run(late_ok: bool) -> list[str]:
    """a sends at tick 3 (due at 4); b's second incarnation, listening already, first acts at 5 and has it then."""
    ledger = RfLedger(FaultPlan(), seed=1, late_ok=late_ok)
    ledger.on_act("b", 1, 1, [])
    ledger.on_act("a", 1, 1, [])
    ledger.on_sent("a", 1, 0, "chirp", 3)
    ledger.on_act("b", 2, 5, [MsgId("a", 1, 0)])
    return [v.detail for v in ledger.audit(6)[1]]


def test_on_a_wall_clock_a_new_incarnation_may_hear_what_was_sent_before_its_first_act() -> None:
    assert _rejoined_run(late_ok=True) == []
    # In lockstep a restarted creature first acts at the tick it joins: nothing sent before can reach it.
    assert _rejoined_run(late_ok=False) == ["a.1.0 delivered to b at 5 but due at [4]"]
