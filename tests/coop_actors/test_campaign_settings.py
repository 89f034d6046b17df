"""Fault specs, the campaign grid, run keys and the results file."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import msgspec
import pytest

from coop_actors.campaign.context import context_of
from coop_actors.campaign.records import (
    CounterTotals,
    RunRecord,
    append_record,
    find_record,
    load_records,
    make_record,
    read_results,
    repair_tail,
)
from coop_actors.campaign.runner import _last_summary
from coop_actors.campaign.settings import (
    RunSpec,
    Setting,
    campaign_plan,
    coop_run_argv,
    fault_plan,
    run_key,
)
from coop_actors.campaign.shrink import shrink
from coop_actors.scenarios import resolve_scenario
from protocol.errors import CoopError, ScenarioError
from protocol.faults import Kill, LinkFaults, Partition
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
from protocol.summary import CreatureTally, RunSummary, Timing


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


def test_reorder_is_a_grid_axis_and_kind_faults_go_with_every_point() -> None:
    sc = resolve_scenario("paper")
    plan = campaign_plan(
        "paper", sc, [1], [0.0, 0.2], reorders=[0.0, 0.3], kinds=["help_req:reorder=0.50", "chirp:loss=0.1"]
    )
    assert [(s.loss, s.reorder) for s in plan.settings] == [(0.0, 0.0), (0.0, 0.3), (0.2, 0.0), (0.2, 0.3)]
    assert all(s.kinds == ("help_req:reorder=0.5", "chirp:loss=0.1") for s in plan.settings), "canonical specs"
    assert plan.settings[1].label == "loss=0 lat=1 reorder=0.3 kind=help_req:reorder=0.5 kind=chirp:loss=0.1"
    assert plan.settings[1].fault_count == 3
    with pytest.raises(ScenarioError, match="help_req is given twice"):
        campaign_plan("paper", sc, [1], kinds=["help_req:loss=0.1", "help_req:dup=0.1"])
    with pytest.raises(ScenarioError, match="'help' is not an RF message kind"):
        campaign_plan("paper", sc, [1], kinds=["help:loss=0.1"])


def test_a_run_line_carries_reorder_and_kind_faults_and_the_plan_has_them() -> None:
    sc = resolve_scenario("paper")
    s = Setting(loss=0.1234567891, reorder=0.3, kinds=("help_req:loss=0.5",))
    argv = coop_run_argv("paper", s, 2, None, base=sc.faults)
    assert argv == [
        "paper",
        "--seed",
        "2",
        "--loss",
        "0.1234567891",
        "--reorder",
        "0.3",
        "--kind",
        "help_req:loss=0.5",
        "--no-trace",
    ]
    assert "--reorder" not in coop_run_argv("paper", Setting(), 2, None, base=sc.faults)
    plan = fault_plan(sc.faults, s)
    assert plan.reorder == 0.3 and plan.kinds == {"help_req": LinkFaults(loss=0.5)}
    assert plan.link("help_req").loss == 1 - (1 - 0.1234567891) * 0.5


def test_a_setting_without_reorder_or_kinds_keeps_the_run_key_it_had_before_they_existed() -> None:
    s = Setting(loss=0.2, latency=(1, 3), partitions=("0..9:b1/r1",))
    before = {"loss": 0.2, "latency": [1, 3], "dup": 0.0, "partitions": ["0..9:b1/r1"], "kills": []}
    doc = {"scenario": "abc", "setting": before, "seed": 1, "max_ticks": 300}
    assert (
        run_key("abc", s, 1, 300)
        == hashlib.blake2b(json.dumps(doc, sort_keys=True).encode(), digest_size=6).hexdigest()
    )
    assert run_key("abc", Setting(loss=0.2, latency=(1, 3), reorder=0.1), 1, 300) != run_key(
        "abc", Setting(loss=0.2, latency=(1, 3)), 1, 300
    )


def test_shrinking_drops_reorder_and_kind_faults_and_moves_reorder_towards_zero() -> None:
    full = Setting(loss=0.3, reorder=0.8, kinds=("help_req:loss=0.5", "chirp:dup=0.2"))
    needs_help_req = shrink(full, lambda s: "help_req:loss=0.5" in s.kinds)
    assert needs_help_req.smallest == Setting(kinds=("help_req:loss=0.5",))
    steps = [step.what for step in needs_help_req.steps]
    assert steps[:3] == ["drop all loss", "drop all reorder", "drop all kind faults"]
    assert "drop kind chirp:dup=0.2" in steps
    needs_reorder = shrink(full, lambda s: s.reorder >= 0.2)
    assert needs_reorder.smallest == Setting(reorder=0.2)


def record(key: str, index: int = 0, setting: Setting | None = None) -> RunRecord:
    """A finished, successful run of the paper scenario with seed 1."""
    s = setting or Setting()
    return RunRecord(
        key=key,
        index=index,
        plan_index=index,
        scenario="paper",
        setting=s.label,
        settings=s,
        seed=1,
        max_ticks=300,
        run_id=f"run-{key}",
        outcome="done",
        ok=True,
        ticks=250,
        tasks=[],
        failures=[],
        failed_checkers=[],
        verdicts=[],
        counters=CounterTotals(rf_sent=12),
        help_requests=0,
        locate_hops=[1],
        trace_digest="abc",
        reproduce="coop run paper --seed 1",
        exit_code=0,
        wall_s=2.5,
        timing=Timing(startup_s=0.4, ticks_per_s=120.0, run_s=2.1),
    )


def test_records_are_appended_one_line_each_and_found_by_key_or_index(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    for i, key in enumerate(("aa", "bb", "cc")):
        append_record(path, record(key, i, Setting(loss=0.3, partitions=("0..9:b1/r1",))))
    records = load_records(path)
    assert [r.key for r in records] == ["aa", "bb", "cc"]
    assert records[1] == record("bb", 1, Setting(loss=0.3, partitions=("0..9:b1/r1",))), "a record reads back equal"
    assert find_record(records, "bb").index == 1 and find_record(records, "2").key == "cc"
    with pytest.raises(CoopError, match="no run"):
        find_record(records, "zz")


def test_a_record_has_no_trace_or_error_field_unless_it_has_one(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    append_record(path, record("aa"))
    append_record(path, msgspec.structs.replace(record("bb"), trace="t.mcap", error="exited 1"))
    plain, traced = (json.loads(line) for line in path.read_text().splitlines())
    assert "trace" not in plain and "error" not in plain
    assert (traced["trace"], traced["error"]) == ("t.mcap", "exited 1")
    assert plain["settings"] == {
        "loss": 0.0,
        "latency": [1, 1],
        "dup": 0.0,
        "partitions": [],
        "kills": [],
        "reorder": 0.0,
        "kinds": [],
        "robot": [],
    }


def test_a_line_torn_by_a_kill_is_skipped_counted_and_cut_before_the_next_append(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    append_record(path, record("aa"))
    with open(path, "a") as f:
        f.write('{"key": "bb", "tas')  # the writer died mid-line
    results = read_results(path)
    assert [r.key for r in results.records] == ["aa"] and results.unreadable == 1
    repair_tail(path)
    append_record(path, record("cc"))
    assert [json.loads(line)["key"] for line in path.read_text().splitlines()] == ["aa", "cc"]


def test_a_line_that_is_not_a_record_is_skipped_and_counted(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    path.write_text('{"key": "aa", "seed": "one"}\n[1, 2]\n\n')
    append_record(path, record("bb"))
    results = read_results(path)
    assert [r.key for r in results.records] == ["bb"] and results.unreadable == 2


# A line as campaigns wrote it before records were typed: a run that gave no summary (timing {}, an error).
OLD_LINE = (
    '{"key":"38175ea01640","index":1,"plan_index":0,"scenario":"paper","setting":"loss=0.3 lat=1",'
    '"settings":{"loss":0.3,"latency":[1,1],"dup":0.0,"partitions":[],"kills":[]},"seed":1,"max_ticks":400,'
    '"run_id":"","outcome":"harness_timeout","ok":false,"ticks":0,"tasks":[{"creature":"r3","kind":"retrieve",'
    '"target":"Cylinder1","status":"failed","ticks":399,"reason":"out_of_ticks"}],"failures":[{"creature":"r3",'
    '"kind":"retrieve","target":"Cylinder1","status":"failed","reason":"out_of_ticks","cause":"out_of_ticks",'
    '"tick":400}],"failed_checkers":["task_ends"],"verdicts":[{"checker":"one_holder","kind":"safety","ok":true},'
    '{"checker":"task_ends","kind":"liveness","ok":false,"tick":120,"detail":"r3 retrieve Cylinder1 still pending",'
    '"count":1}],"counters":{"rf_sent":41,"rf_delivered":58,"rf_dropped":106,"rf_duplicated":0,"rf_missing":0,'
    '"rf_late":0,"missed_ticks":0,"ops_overruns":0,"state_overruns":0,"rf_overruns":0,"rejected":0},'
    '"help_requests":0,"locate_hops":[],"trace_digest":"","reproduce":"","exit_code":null,"wall_s":90.0,'
    '"timing":{},"error":"timed out"}'
)


def test_a_results_file_written_before_records_were_typed_still_loads(tmp_path: Path) -> None:
    path = tmp_path / "results.jsonl"
    path.write_text(OLD_LINE + "\n")
    [r] = load_records(path)
    assert (r.outcome, r.settings, r.counters.rf_dropped, r.error) == (
        "harness_timeout",
        Setting(loss=0.3),
        106,
        "timed out",
    )
    assert [(f.creature, f.cause) for f in r.failures] == [("r3", "out_of_ticks")]
    assert [(v.checker, v.tick) for v in r.verdicts if not v.ok] == [("task_ends", 120)]
    assert r.timing == Timing() and r.trace is None


def test_the_summary_a_run_prints_last_is_decoded_and_one_that_does_not_decode_is_none() -> None:
    summary = RunSummary(run_id="r1", seed=3, outcome="done", ticks=12)
    out = b"starting\n" + msgspec.json.encode(summary) + b"\n"
    assert _last_summary(out) == summary
    assert _last_summary(b'{"run_id": "r1", "seed": "three"}\n') is None
    assert _last_summary(b"coop run: bad arguments\n") is None


def test_a_second_invocation_plans_the_same_keys_so_resume_finds_the_recorded_runs(tmp_path: Path) -> None:
    # What --resume skips is decided by these keys (the skipping itself: the interrupted-campaign fleet test).
    sc = resolve_scenario("paper")
    plan = campaign_plan("paper", sc, [1, 2, 3], [0.0, 0.3])
    path = tmp_path / "results.jsonl"
    for r in plan.runs[:4]:
        append_record(path, record(r.key, r.index, r.setting))
    again = campaign_plan("paper", sc, [1, 2, 3], [0.0, 0.3])
    assert [r.key for r in again.runs] == [r.key for r in plan.runs]
    assert len({r.key for r in again.runs}) == len(again.runs)
    assert [r.key for r in load_records(path)] == [r.key for r in again.runs[:4]]


def test_a_second_campaign_in_the_same_folder_is_refused_while_the_first_runs(tmp_path: Path) -> None:
    from coop_actors.campaign.runner import _lock

    first = _lock(tmp_path)
    with pytest.raises(ScenarioError, match="another campaign"):
        _lock(tmp_path)
    first.close()
    _lock(tmp_path).close()


def test_a_run_whose_creatures_acted_with_messages_missing_is_recorded_not_reproducible_even_without_a_trace() -> None:
    ctx = context_of(resolve_scenario("swarm"))
    spec = RunSpec(Setting(), 1, "k1", 0)
    clean = RunSummary(run_id="r", seed=1, outcome="max_ticks", ticks=10, counters={"w1": CreatureTally()})
    stalled = msgspec.structs.replace(clean, counters={"w1": CreatureTally(rf_missing=3)})
    assert make_record(spec, "swarm", None, clean, ctx, 0).reproducible
    assert not make_record(spec, "swarm", None, stalled, ctx, 0).reproducible
