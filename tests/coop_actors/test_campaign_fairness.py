"""Bug or fault-explained: the rule that tells a co-op bug from a failure its faults explain."""

from __future__ import annotations

from coop_actors.campaign.checks import Verdict
from coop_actors.campaign.classify import TaskFailure
from coop_actors.campaign.context import RunContext, TaskWindow
from coop_actors.campaign.fairness import classify_run, fair_for
from protocol.faults import FaultPlan, Kill, LinkFaults, Partition
from protocol.messages import TaskResult
from protocol.radio import Radio

KINDS = {"b1": "beacon", "b2": "beacon", "r1": "retriever", "r2": "retriever", "r3": "retriever"}


def ctx(**plan: object) -> RunContext:
    return RunContext(plan=FaultPlan(**plan), max_ticks=3000, kinds=KINDS)  # type: ignore[arg-type]


def window(creature: str = "r3", start: int = 1, end: int = 500) -> TaskWindow:
    return TaskWindow(0, TaskResult(creature, "retrieve", "Cylinder1", "failed", end - start), start, end)


def failed(creature: str = "r3", reason: str = "stuck_without_help", status: str = "failed") -> TaskFailure:
    return TaskFailure(creature=creature, kind="retrieve", target="Cylinder1", status=status, reason=reason, tick=500)


def classify(c: RunContext, *fails: TaskFailure, verdicts: list[Verdict] | None = None, outcome: str = "failed") -> str:
    windows = {(f.creature, f.tick): window(f.creature) for f in fails}
    return classify_run(not fails and not verdicts, outcome, verdicts or [], list(fails), windows, c)[0]


def test_a_task_failing_under_heavy_but_uncertain_loss_duplication_and_latency_is_a_bug() -> None:
    assert classify(ctx(loss=0.4, dup=0.2, latency=(1, 5), reorder=0.3), failed()) == "bug"


def test_certain_loss_on_any_kind_explains_a_failure() -> None:
    assert classify(ctx(loss=1.0), failed()) == "fault-explained"
    assert classify(ctx(kinds={"help_req": LinkFaults(loss=1.0)}), failed()) == "fault-explained"


def test_a_partition_in_force_while_the_task_ran_explains_it_and_one_before_it_does_not() -> None:
    during = ctx(partitions=[Partition(100, 200, [["r3"], ["b1", "b2", "r1", "r2"]])])
    assert fair_for(during, window()) == (False, "partition 100..200 in force")
    before = ctx(partitions=[Partition(0, 1, [["r3"], ["b1"]])])
    assert fair_for(before, window(start=5)) == (True, "")


def test_a_kill_of_the_task_s_own_retriever_or_a_beacon_explains_it_but_of_a_bystander_does_not() -> None:
    assert classify(ctx(kills=[Kill("r3", 100, 200)]), failed()) == "fault-explained"
    assert classify(ctx(kills=[Kill("b1", 100)]), failed()) == "fault-explained"
    assert classify(ctx(kills=[Kill("r1", 100, 200)]), failed()) == "bug"


def test_a_kill_that_ended_before_the_task_began_leaves_the_task_fair() -> None:
    assert fair_for(ctx(kills=[Kill("r3", 60, 90)]), window(start=91)) == (True, "")


def test_a_safety_violation_is_a_bug_whatever_the_faults_and_a_clean_run_is_ok() -> None:
    broken = [Verdict("help", "safety", False, 40, "r1 confirmed two helpers", 1)]
    assert classify(ctx(loss=1.0), verdicts=broken, outcome="done") == "bug"
    assert classify(ctx(), outcome="done") == "ok"


def test_an_operator_s_doing_or_a_killed_task_is_fault_explained_and_a_fleet_that_never_finished_a_bug() -> None:
    assert classify(ctx(), failed(reason="superseded")) == "fault-explained"
    assert classify(ctx(), failed(status="killed", reason="killed")) == "fault-explained"
    assert classify(ctx(), outcome="harness_timeout") == "bug"


def test_a_radio_with_a_range_is_certain_loss_beyond_it_so_it_explains_a_failure() -> None:
    ranged = ctx(radio=Radio(range=400.0, certain=200.0))
    assert fair_for(ranged, window()) == (False, "radio range 400 (certain loss beyond it)")
    assert classify(ranged, failed()) == "fault-explained"


def test_a_battery_that_ran_flat_under_the_task_explains_it_even_when_a_peer_carried_it_on() -> None:
    fails = [failed(reason="out_of_ticks")]
    windows = {("r3", 500): window()}
    assert classify_run(False, "failed", [], fails, windows, ctx(), {"r3": 120}) == (
        "fault-explained",
        "r3 retrieve: r3 ran flat at 120",
    )
    assert classify_run(False, "failed", [], fails, windows, ctx(), {"r1": 120})[0] == "bug"  # a bystander's
    assert fair_for(ctx(), window(end=100), {"r3": 120}) == (True, "")  # flat only after the task ended
