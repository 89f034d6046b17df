"""Checkers and failure classification on hand-built run summaries: each can fail, and each can pass."""

from __future__ import annotations

from typing import Any

import msgspec
import pytest

from coop_actors.campaign.checks import Verdict, bounds_for, check_run
from coop_actors.campaign.classify import TaskFailure, classify_task, failures
from coop_actors.campaign.context import RunContext, task_windows
from protocol.faults import FaultPlan, Partition
from protocol.kinds import CreatureKind, EventKind
from protocol.messages import Event, TaskResult
from protocol.summary import CheckResult, Checks, Finding, ProcessInfo, RunSummary

KINDS: dict[str, CreatureKind] = {
    "b1": "beacon",
    "b2": "beacon",
    "r1": "retriever",
    "r2": "retriever",
    "r3": "retriever",
}


def ctx(plan: FaultPlan | None = None, sleeps: tuple[tuple[int, str, bool], ...] = ()) -> RunContext:
    return RunContext(plan=plan or FaultPlan(), max_ticks=3000, kinds=KINDS, radius=400, speed=5, sleeps=sleeps)


def ev(tick: int, kind: EventKind, creature: str = "r3", **kw: Any) -> Event:
    return Event(tick=tick, kind=kind, creature=creature, **kw)


def retrieve(status: str = "done", ticks: int = 100, reason: str = "", creature: str = "r3") -> TaskResult:
    return TaskResult(creature=creature, kind="retrieve", target="Cyl1", status=status, ticks=ticks, reason=reason)


def summary(
    events: list[Event] | None = None,
    tasks: list[TaskResult] | None = None,
    ticks: int = 200,
    safety: list[Finding] | None = None,
    rf: list[Finding] | None = None,
    processes: list[ProcessInfo] | None = None,
) -> RunSummary:
    return RunSummary(
        run_id="t1",
        seed=1,
        ticks=ticks,
        outcome="done",
        events=events or [],
        tasks=tasks or [],
        checks=Checks(safety=CheckResult(violations=safety or []), rf_delivery=CheckResult(violations=rf or [])),
        processes=processes or [],
    )


def verdict(s: RunSummary, name: str, c: RunContext | None = None) -> Verdict:
    [v] = [v for v in check_run(s, c or ctx()) if v.checker == name]
    return v


def test_a_clean_run_passes_every_checker() -> None:
    s = summary([ev(1, "task_started", object="Cyl1", reason="retrieve"), ev(5, "located"), ev(40, "grasped")])
    assert all(v.ok for v in check_run(s, ctx()))
    assert len(check_run(s, ctx())) == 9


@pytest.mark.parametrize("checker", ["one_holder", "no_overlap", "inside_area"])
def test_a_world_safety_violation_fails_its_checker_at_the_first_tick(checker: str) -> None:
    bad = summary(safety=[Finding(checker, 30, "b"), Finding(checker, 12, "a")])
    v = verdict(bad, checker)
    assert (v.ok, v.tick, v.detail, v.count) == (False, 12, "a", 2)
    assert verdict(summary(), checker).ok


def test_a_message_delivered_that_the_injector_dropped_fails_rf_delivery() -> None:
    bad = summary(rf=[Finding("rf_delivery", 7, "r1.1.3 to b1 at 7 but dropped by the injector")])
    assert not verdict(bad, "rf_delivery").ok and verdict(bad, "rf_delivery").tick == 7
    assert verdict(summary(), "rf_delivery").ok


def test_a_process_that_exits_non_zero_fails_no_exception_but_a_scheduled_sigkill_does_not() -> None:
    killed = ProcessInfo("r2.1", "creature", 9, exit_code=-9)
    scheduled = summary([ev(50, "killed", "r2")], processes=[killed, ProcessInfo("r2.2", "creature", 10, exit_code=0)])
    assert verdict(scheduled, "no_exception").ok
    unscheduled = summary(processes=[killed])
    assert "signal 9" in verdict(unscheduled, "no_exception").detail
    crashed = summary(processes=[ProcessInfo("world", "world", 3, exit_code=1)])
    assert "exit code 1" in verdict(crashed, "no_exception").detail


def test_a_brain_that_raised_fails_no_exception_at_its_tick() -> None:
    v = verdict(summary([ev(17, "brain_error", "b1", reason="ZeroDivisionError")]), "no_exception")
    assert (v.ok, v.tick) == (False, 17) and "ZeroDivisionError" in v.detail


def test_taking_a_task_between_sleep_and_wakeup_fails_asleep_acting() -> None:
    c = ctx(sleeps=((10, "r1", True), (50, "r1", False)))
    v = verdict(summary([ev(20, "task_started", "r1", reason="move")]), "asleep_acting", c)
    assert (v.ok, v.tick) == (False, 20)
    # Commands of one tick apply in order, so the sleep and wakeup ticks themselves are not judged.
    awake = summary([ev(10, "task_started", "r1"), ev(50, "help_claimed", "r1"), ev(60, "task_started", "r1")])
    assert verdict(awake, "asleep_acting", c).ok


def test_a_retriever_never_answered_about_its_target_fails_locate_answered() -> None:
    bound = bounds_for(ctx()).locate
    started = [ev(1, "task_started", object="Cyl1", reason="retrieve")]
    v = verdict(summary(started, ticks=bound + 50), "locate_answered")
    assert (v.ok, v.tick) == (False, 1 + bound)
    failed_in_time = summary([*started, ev(bound - 10, "locate_failed", reason="no_beacon_saw_it")], ticks=bound)
    assert verdict(failed_in_time, "locate_answered").ok


def test_a_retriever_nobody_answers_with_a_sighting_gets_the_brains_backoff_between_asks_and_no_more() -> None:
    bound = bounds_for(ctx()).locate
    started = [ev(1, "task_started", object="Cyl1", reason="retrieve")]
    nobody = [ev(20, "locate_failed", reason="no_beacon_saw_it"), ev(40, "locate_failed", reason="no_beacon_saw_it")]
    # After two failures the next ask may wait 30 << 2 = 120 ticks, then the answer the bound.
    answered = 40 + 120 + bound - 1
    late_but_fair = summary([*started, *nobody, ev(answered, "located")], ticks=answered + 1)
    assert verdict(late_but_fair, "locate_answered").ok
    too_late = summary([*started, *nobody, ev(answered + 6, "located")], ticks=answered + 7)
    assert not verdict(too_late, "locate_answered").ok
    # An obstructed view is asked again at the plain interval: no backoff.
    hidden = [ev(20, "locate_failed", reason="obstructed:Block2"), ev(40, "locate_failed", reason="obstructed:Block2")]
    seen = 40 + 30 + bound + 5
    assert not verdict(summary([*started, *hidden, ev(seen, "located")], ticks=seen + 1), "locate_answered").ok


def test_a_retriever_that_grasped_its_target_needs_no_more_answers() -> None:
    bound = bounds_for(ctx()).locate
    s = summary([ev(1, "task_started", reason="retrieve"), ev(4, "located"), ev(30, "grasped")], ticks=5 * bound)
    assert verdict(s, "locate_answered").ok
    stale = summary([ev(1, "task_started", reason="retrieve"), ev(4, "located")], ticks=5 * bound)
    assert not verdict(stale, "locate_answered").ok, "a re-locate is due after a located before the grasp"


def test_a_creature_left_waiting_for_help_fails_help_wait() -> None:
    bound = bounds_for(ctx()).help_wait
    v = verdict(summary([ev(10, "help_requested")], ticks=bound + 100), "help_wait")
    assert (v.ok, v.tick) == (False, 10 + bound) and "still waiting" in v.detail
    for end in ("help_received", "help_withdrawn", "help_timeout", "task_failed"):
        assert verdict(summary([ev(10, "help_requested"), ev(80, end)], ticks=bound + 100), "help_wait").ok, end


def test_a_task_still_pending_long_after_the_last_fault_fails_task_ends() -> None:
    settle = bounds_for(ctx()).settle
    pending = [retrieve("failed", settle + 100, "out_of_ticks")]
    start = [ev(1, "task_started", object="Cyl1", reason="retrieve")]
    v = verdict(summary(start, pending, ticks=settle + 101), "task_ends")
    assert (v.ok, v.tick) == (False, 1 + settle)
    late_fault = ctx(FaultPlan(partitions=[Partition(0, settle, [["b1"], ["r3"]])]))
    assert verdict(summary(start, pending, ticks=settle + 101), "task_ends", late_fault).ok, "not enough quiet time"
    assert not verdict(summary(start, [retrieve("failed", 50, "")]), "task_ends").ok, "a failure needs a reason"
    assert verdict(summary(start, [retrieve("failed", 50, "target_never_located")]), "task_ends").ok


def test_a_verdict_in_json_names_checker_tick_and_detail_only_when_it_failed() -> None:
    passed = Verdict("help_wait", "liveness", True)
    assert msgspec.to_builtins(passed) == {"checker": "help_wait", "kind": "liveness", "ok": True}
    failed = Verdict("help_wait", "liveness", False, 9, "x", 1)
    assert msgspec.to_builtins(failed) == {
        "checker": "help_wait",
        "kind": "liveness",
        "ok": False,
        "tick": 9,
        "detail": "x",
        "count": 1,
    }
    assert msgspec.json.decode(msgspec.json.encode(failed), type=Verdict) == failed


# ---------------------------------------------------------------- classification


def one_failure(events: list[Event], task: TaskResult, c: RunContext | None = None) -> str:
    s = summary([ev(1, "task_started", object="Cyl1", reason="retrieve"), *events], [task], ticks=1000)
    [w] = task_windows(s)
    return classify_task(w, s, c or ctx())


def test_a_target_no_beacon_could_be_reached_for_is_cut_off_from_beacons() -> None:
    cut = ctx(FaultPlan(partitions=[Partition(0, 1000, [["b1", "b2"], ["r1", "r2", "r3"]])]))
    fails = [ev(75, "locate_failed", reason="no_beacon_saw_it"), ev(300, "task_failed", reason="target_never_located")]
    task = retrieve("failed", 299, "target_never_located")
    assert one_failure(fails, task, cut) == "cut_off_from_beacons"
    assert one_failure(fails, task) == "target_never_located"
    # A one-way cut of the beacons' replies is just as fatal: the locate needs both directions.
    oneway = ctx(FaultPlan(partitions=[Partition(0, 1000, [["b1", "b2"], ["r1", "r2", "r3"]], oneway=True)]))
    assert one_failure(fails, task, oneway) == "cut_off_from_beacons"


def test_a_target_hidden_behind_objects_has_no_beacon_line_of_sight() -> None:
    fails = [ev(75, "locate_failed", reason="obstructed:Block2")]
    assert one_failure(fails, retrieve("failed", 299, "target_never_located")) == "no_beacon_line_of_sight"


def test_help_nobody_claimed_never_arrived_and_help_that_came_left_it_stuck_without_help() -> None:
    asked = [ev(5, "located"), ev(40, "help_requested")]
    task = retrieve("failed", 250, "stuck_without_help")
    assert one_failure(asked, task) == "help_never_arrived"
    claimed = [*asked, ev(45, "help_claimed", "r2", other="r3")]
    assert one_failure(claimed, task) == "stuck_without_help"


def test_killed_superseded_waiting_and_plain_out_of_ticks_are_told_apart() -> None:
    assert one_failure([], retrieve("killed", 40, "killed")) == "killed"
    assert one_failure([], retrieve("failed", 40, "superseded")) == "superseded"
    waiting = [ev(5, "located"), ev(400, "help_requested")]
    assert one_failure(waiting, retrieve("failed", 999, "out_of_ticks")) == "waiting_for_help"
    assert one_failure([ev(5, "located")], retrieve("failed", 999, "out_of_ticks")) == "out_of_ticks"


def test_failures_list_only_failed_tasks_with_reason_cause_and_end_tick() -> None:
    s = summary(
        [ev(1, "task_started", object="Cyl1", reason="retrieve"), ev(1, "task_started", "r1", reason="move", x=1, y=2)],
        [
            retrieve("failed", 99, "target_never_located"),
            TaskResult(creature="r1", kind="move", target="1,2", status="done", ticks=100),
        ],
    )
    assert failures(s, ctx()) == [
        TaskFailure(
            creature="r3",
            kind="retrieve",
            target="Cyl1",
            status="failed",
            reason="target_never_located",
            cause="target_never_located",
            tick=100,
        )
    ]
