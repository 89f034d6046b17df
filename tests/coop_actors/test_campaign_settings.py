"""Fault specs, the campaign grid, run keys and the results file."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from coop_actors.campaign.records import append_record, find_record, load_records, repair_tail
from coop_actors.campaign.settings import (
    Setting,
    campaign_plan,
    coop_run_argv,
    fault_plan,
    run_key,
)
from coop_actors.scenarios import resolve_scenario
from protocol.errors import CoopError, ScenarioError
from protocol.faults import Kill, Partition
from protocol.notation import (
    format_kill,
    format_partition,
    parse_kill,
    parse_list,
    parse_partition,
    parse_probability,
    parse_range,
    parse_seeds,
)


def test_a_partition_spec_names_its_ticks_groups_and_direction() -> None:
    assert parse_partition("0..400:b1,b2/r1,r2,r3") == Partition(0, 400, [["b1", "b2"], ["r1", "r2", "r3"]])
    assert parse_partition("50..120:r3/b1/r1:oneway") == Partition(50, 120, [["r3"], ["b1"], ["r1"]], oneway=True)


@pytest.mark.parametrize(
    ("spec", "why"),
    [
        ("400..0:b1/r1", "must come after"),
        ("0..10:b1,r1", "two non-empty groups"),
        ("0..10:b1/b1", "in two groups"),
        ("0-10:b1/r1", "expected START..END"),
        ("0..10:b1/r1:twoway", "expected START..END"),
        ("0..10:b 1/r1", "not a creature name"),
    ],
)
def test_a_bad_partition_spec_is_refused_with_the_reason(spec: str, why: str) -> None:
    with pytest.raises(ScenarioError, match=why):
        parse_partition(spec)


def test_a_kill_spec_names_the_creature_the_tick_and_an_optional_restart() -> None:
    assert parse_kill("r2@80") == Kill("r2", 80)
    assert parse_kill("b1@100+180") == Kill("b1", 100, 180)
    with pytest.raises(ScenarioError, match="must come after"):
        parse_kill("b1@100+100")
    with pytest.raises(ScenarioError, match="CREATURE@TICK"):
        parse_kill("b1:100")


def test_specs_survive_a_round_trip_through_their_canonical_spelling() -> None:
    for spec in ("0..400:b1,b2/r1,r2,r3", "5..9:a/b/c:oneway"):
        assert format_partition(parse_partition(spec)) == spec
    for spec in ("r2@80", "b1@100+180"):
        assert format_kill(parse_kill(spec)) == spec


def test_seed_loss_and_latency_lists_parse_ranges_and_keep_their_order() -> None:
    assert parse_seeds("1..3,10,2") == [1, 2, 3, 10]
    assert parse_list("0,0.1,0.4", "--loss", parse_probability) == [0.0, 0.1, 0.4]
    assert parse_list("1,1..3,2..8", "--latency", parse_range) == [(1, 1), (1, 3), (2, 8)]
    with pytest.raises(ScenarioError, match=r"outside 0\.\.1"):
        parse_list("0,1.5", "--loss", parse_probability)
    with pytest.raises(ScenarioError, match="empty range"):
        parse_seeds("5..1")


def test_the_grid_is_loss_by_latency_by_dup_with_every_seed_and_one_schedule() -> None:
    sc = resolve_scenario("paper")
    plan = campaign_plan(
        "paper", sc, [1, 2], [0.0, 0.2], [(1, 1), (2, 8)], [0.0, 0.1], ["0..50:b1/r3"], ["r2@10"], max_ticks=300
    )
    assert len(plan.settings) == 2 * 2 * 2 and len(plan.runs) == 16
    assert {(s.loss, s.latency, s.dup) for s in plan.settings} == {
        (loss, lat, dup) for loss in (0.0, 0.2) for lat in ((1, 1), (2, 8)) for dup in (0.0, 0.1)
    }
    assert all(s.partitions == ("0..50:b1/r3",) and s.kills == ("r2@10",) for s in plan.settings)
    assert len({r.key for r in plan.runs}) == 16, "every run has its own key"


def test_a_grid_without_fault_lists_is_the_scenarios_own_faults() -> None:
    sc = resolve_scenario("paper")
    plan = campaign_plan("paper", sc, [1])
    assert plan.settings == [Setting(sc.faults.loss, tuple(sc.faults.latency), sc.faults.dup)]  # type: ignore[arg-type]


def test_a_spec_naming_a_creature_the_scenario_lacks_is_refused() -> None:
    with pytest.raises(ScenarioError, match="no creature named 'r9'"):
        campaign_plan("paper", resolve_scenario("paper"), [1], kills=["r9@5"])


def test_a_run_key_changes_with_faults_seed_and_tick_limit_and_nothing_else() -> None:
    s = Setting(loss=0.2, latency=(1, 3))
    key = run_key("abc", s, 1, 300)
    assert key == run_key("abc", Setting(loss=0.2, latency=(1, 3)), 1, 300)
    others = {
        run_key("abd", s, 1, 300),
        run_key("abc", Setting(loss=0.3, latency=(1, 3)), 1, 300),
        run_key("abc", s, 2, 300),
        run_key("abc", s, 1, None),
    }
    assert key not in others and len(others) == 4


def test_a_run_line_leaves_out_link_faults_equal_to_the_scenarios_and_carries_the_schedule() -> None:
    sc = resolve_scenario("paper")
    s = Setting(loss=0.3, partitions=("0..9:b1/r1",), kills=("r2@5+9",))
    argv = coop_run_argv("paper", s, 4, 200, base=sc.faults)
    run = ["paper", "--seed", "4", "--loss", "0.3"]
    assert argv == [*run, "--partition", "0..9:b1/r1", "--kill", "r2@5+9", "--max-ticks", "200", "--no-trace"]
    assert coop_run_argv("paper", s, 4, None, trace="t.mcap", base=sc.faults)[-2:] == ["--trace", "t.mcap"]
    plan = fault_plan(sc.faults, s)
    assert (
        plan.loss == 0.3 and plan.partitions == [Partition(0, 9, [["b1"], ["r1"]])] and plan.kills == [Kill("r2", 5, 9)]
    )


def test_records_are_appended_one_line_each_and_found_by_key_or_index(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    for i, key in enumerate(("aa", "bb", "cc")):
        append_record(path, {"key": key, "index": i})
    records = load_records(path)
    assert [r["key"] for r in records] == ["aa", "bb", "cc"]
    assert find_record(records, "bb")["index"] == 1 and find_record(records, "2")["key"] == "cc"
    with pytest.raises(CoopError, match="no run"):
        find_record(records, "zz")


def test_a_line_torn_by_a_kill_is_skipped_and_cut_before_the_next_append(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    append_record(path, {"key": "aa"})
    with open(path, "a") as f:
        f.write('{"key": "bb", "tas')  # the writer died mid-line
    assert [r["key"] for r in load_records(path)] == ["aa"]
    repair_tail(path)
    append_record(path, {"key": "cc"})
    assert [json.loads(line)["key"] for line in path.read_text().splitlines()] == ["aa", "cc"]


def test_a_second_invocation_plans_the_same_keys_so_resume_finds_the_recorded_runs(tmp_path: Path) -> None:
    # What --resume skips is decided by these keys (the skipping itself: the interrupted-campaign fleet test).
    sc = resolve_scenario("paper")
    plan = campaign_plan("paper", sc, [1, 2, 3], [0.0, 0.3])
    path = tmp_path / "results.jsonl"
    for r in plan.runs[:4]:
        append_record(path, {"key": r.key})
    again = campaign_plan("paper", sc, [1, 2, 3], [0.0, 0.3])
    assert [r.key for r in again.runs] == [r.key for r in plan.runs]
    assert len({r.key for r in again.runs}) == len(again.runs)
    assert [r["key"] for r in load_records(path)] == [r.key for r in again.runs[:4]]


def test_a_second_campaign_in_the_same_folder_is_refused_while_the_first_runs(tmp_path: Path) -> None:
    from coop_actors.campaign.runner import _lock

    first = _lock(tmp_path)
    with pytest.raises(ScenarioError, match="another campaign"):
        _lock(tmp_path)
    first.close()
    _lock(tmp_path).close()
