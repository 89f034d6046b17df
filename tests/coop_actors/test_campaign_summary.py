"""Wilson intervals, per-setting summaries, summary.csv and --json, shrinking with a fake runner, beacon layouts."""

from __future__ import annotations

import csv
import io
import json
import math
import tomllib
from pathlib import Path

import pytest

from coop_actors.campaign.beacons import (
    PLACEMENTS,
    Placement,
    PlacementSummary,
    Retrieval,
    beacon_sites,
    make_layout,
    rim_sites,
    scenario_data,
    scenario_for,
    summarise_beacons,
    to_toml,
)
from coop_actors.campaign.classify import TaskFailure
from coop_actors.campaign.plots import plot_beacons, plot_campaign
from coop_actors.campaign.records import CounterTotals, RunRecord
from coop_actors.campaign.settings import Setting
from coop_actors.campaign.shrink import same_failure, shrink
from coop_actors.campaign.stats import percentile, summarise, summary_csv, wilson
from protocol.radio import Radio
from protocol.scenario import parse_scenario


def test_the_wilson_interval_matches_the_textbook_values() -> None:
    lo, hi = wilson(8, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.4902, 0.9433)
    assert wilson(0, 20)[0] == 0.0 and round(wilson(0, 20)[1], 4) == 0.1611
    assert wilson(20, 20)[1] == 1.0
    assert wilson(0, 0) == (0.0, 1.0), "no runs: nothing is known"


def test_the_interval_narrows_as_runs_grow_and_always_holds_the_rate() -> None:
    widths = []
    for n in (10, 100, 1000):
        lo, hi = wilson(n // 2, n)
        assert lo < 0.5 < hi
        widths.append(hi - lo)
    assert widths == sorted(widths, reverse=True)


def test_percentiles_interpolate_between_ranks() -> None:
    assert percentile([3, 1, 2], 50) == 2.0
    assert percentile([1, 2, 3, 4], 90) == pytest.approx(3.7)
    assert percentile([], 50) is None


KILLED = TaskFailure(creature="r3", kind="retrieve", target="C", status="killed", reason="killed", cause="killed")


def rec(
    loss: str,
    seed: int,
    ok: bool,
    ticks: int = 100,
    failures: list[TaskFailure] | None = None,
    checkers: list[str] | None = None,
) -> RunRecord:
    """A run of the paper scenario at this loss: 10 messages sent, 5 deliveries lost, 2 help requests."""
    return RunRecord(
        key=f"{loss}-{seed}",
        index=seed,
        plan_index=seed,
        scenario="paper",
        setting=f"loss={loss}",
        settings=Setting(loss=float(loss)),
        seed=seed,
        max_ticks=None,
        run_id=f"run{seed}",
        outcome="done" if ok else "failed",
        ok=ok,
        ticks=ticks,
        tasks=[],
        failures=failures if failures is not None else ([] if ok else [KILLED]),
        failed_checkers=checkers or [],
        verdicts=[],
        counters=CounterTotals(rf_sent=10, rf_dropped=4, rf_missing=1),
        help_requests=2,
        locate_hops=[1, 2],
        trace_digest="d",
        reproduce=f"coop run paper --seed {seed}",
        exit_code=0,
        wall_s=1.0,
    )


RECORDS = [rec("0", 1, True, 240), rec("0", 2, True, 260), rec("0.3", 1, True, 300), rec("0.3", 2, False, 900)]


def test_records_are_summarised_per_setting_with_rates_ticks_messages_and_causes() -> None:
    a, b = summarise(RECORDS)
    assert (a.label, a.runs, a.successes, a.success_rate) == ("loss=0", 2, 2, 1.0)
    assert (b.runs, b.failures, dict(b.causes)) == (2, 1, {"killed": 1})
    d = b.to_json()
    assert d["median_ticks"] == 300 and d["rf_lost_mean"] == 5 and d["locate_hops_mean"] == 1.5
    assert d["loss"] == 0.3 and d["success_rate"] == 0.5 and d["failures"] == 1
    assert d["ci95"] == [round(x, 4) for x in wilson(1, 2)]


def test_a_checker_failure_counts_against_success_and_is_named() -> None:
    [s] = summarise([rec("0", 1, False, failures=[], checkers=["rf_delivery"])])
    assert s.violations == 1 and dict(s.checkers) == {"rf_delivery": 1}


def test_summary_csv_has_one_row_per_setting_with_its_interval() -> None:
    rows = list(csv.DictReader(io.StringIO(summary_csv(summarise(RECORDS)))))
    assert [r["setting"] for r in rows] == ["loss=0", "loss=0.3"]
    assert rows[1]["success_rate"] == "0.5" and rows[1]["causes"] == "killed=1" and rows[1]["latency"] == "1..1"
    assert float(rows[1]["ci95_lo"]) < 0.5 < float(rows[1]["ci95_hi"])


def test_the_json_of_a_setting_carries_its_settings_success_rate_runs_and_failures() -> None:
    for s in summarise(RECORDS):
        doc = json.loads(json.dumps(s.to_json()))
        assert {"loss", "latency", "dup", "partitions", "kills", "success_rate", "runs", "failures"} <= set(doc)


def test_campaign_and_beacon_plots_are_written_as_png(tmp_path: Path) -> None:
    paths = plot_campaign(RECORDS, summarise(RECORDS), tmp_path, "paper")
    rows = [
        PlacementSummary(beacons=2, placement="diagonal", layouts=10, successes=6, success_rate=0.6, ci95=(0.5, 0.7))
    ]
    paths.append(plot_beacons(rows, tmp_path / "beacons.png", "t"))
    for p in paths:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", p


# ---------------------------------------------------------------- shrinking


FULL = Setting(
    loss=0.4, latency=(2, 8), dup=0.1, partitions=("0..400:b1,b2/r3", "10..20:r1/r2"), kills=("r2@5", "b1@9")
)


def test_shrinking_keeps_only_the_fault_the_failure_needs() -> None:
    tried: list[Setting] = []

    def fails(s: Setting) -> bool:
        tried.append(s)
        return "0..400:b1,b2/r3" in s.partitions

    result = shrink(FULL, fails)
    assert result.smallest == Setting(partitions=("0..400:b1,b2/r3",))
    assert len(tried) == len(set(tried)), "a deterministic run is never tried twice"
    assert [s.what for s in result.steps][:5] == [
        "drop all loss",
        "drop all latency",
        "drop all dup",
        "drop all partitions",
        "drop all kills",
    ]


def test_shrinking_moves_loss_towards_zero_while_the_failure_holds() -> None:
    result = shrink(Setting(loss=0.8), lambda s: s.loss >= 0.2)
    assert result.smallest == Setting(loss=0.2)
    assert all(step.setting.loss < 0.8 for step in result.steps)


def test_shrinking_drops_partitions_and_kills_one_by_one_when_a_whole_kind_is_needed() -> None:
    result = shrink(FULL, lambda s: "b1@9" in s.kills and s.partitions != ())
    assert result.smallest.kills == ("b1@9",) and len(result.smallest.partitions) == 1


def test_shrinking_a_failure_that_needs_everything_returns_the_original_within_its_run_budget() -> None:
    result = shrink(FULL, lambda s: s == FULL, max_runs=6)
    assert result.smallest == FULL and result.runs <= 6


def test_the_same_failure_is_a_shared_checker_or_the_same_task_failing_for_the_same_cause() -> None:
    cut = TaskFailure(creature="r3", kind="retrieve", target="C", status="failed", cause="cut_off_from_beacons")
    stuck = TaskFailure(creature="r3", kind="retrieve", target="C", status="failed", cause="stuck_without_help")
    original = rec("0.3", 1, False, failures=[cut], checkers=["task_ends"])
    assert same_failure(original, rec("0.3", 2, False, failures=[cut]))
    assert same_failure(original, rec("0.3", 2, False, failures=[], checkers=["task_ends"]))
    assert not same_failure(original, rec("0.3", 2, False, failures=[stuck]))
    assert not same_failure(original, rec("0.3", 2, True))


# ---------------------------------------------------------------- beacon layouts


def test_a_layout_is_a_pure_function_of_seed_and_index() -> None:
    assert make_layout(1, 7) == make_layout(1, 7)
    assert make_layout(1, 7) != make_layout(1, 8) and make_layout(1, 7) != make_layout(2, 7)


def test_layouts_have_8_to_10_separated_objects_three_clear_retrievers_and_a_real_target() -> None:
    for i in range(30):
        lay = make_layout(3, i)
        assert 8 <= len(lay.objects) <= 10
        assert lay.target in {o["name"] for o in lay.objects}
        for p in PLACEMENTS:
            sc = scenario_for(lay, p, vision_range=500.0)  # validates: all inside the work area, names unique
            assert [c.name for c in sc.creatures if c.kind == "beacon"] == [f"b{k + 1}" for k in range(p.beacons)]
            assert all(c.vision_range == 500.0 for c in sc.creatures if c.kind == "beacon")
            assert [c.name for c in sc.creatures if c.kind == "retriever"] == ["r1", "r2", "r3"]
            assert [(c.creature, c.object) for c in sc.commands] == [("r1", lay.target)]  # the others stand by


def test_two_diagonal_beacons_sit_at_the_paper_scenarios_sites_and_rim_beacons_are_evenly_spaced() -> None:
    lay = make_layout(1, 0)
    assert beacon_sites(lay, Placement("diagonal", 2)) == [(300.0, 200.0), (-300.0, -200.0)]
    four = rim_sites(4)
    assert four[0] == (300.0, 200.0) and four[2] == (-300.0, -200.0)
    assert beacon_sites(lay, Placement("side", 2)) == four[:2]  # a pair on one side, 90 degrees apart
    gaps = {round(math.dist(four[k], four[(k + 1) % 4])) for k in range(4)}
    assert len(gaps) == 1
    assert beacon_sites(lay, Placement("random", 2)) == lay.random_sites[:2]


def test_a_layout_written_as_toml_reads_back_as_the_same_scenario() -> None:
    data = scenario_data(make_layout(5, 2), Placement("rim", 3))
    assert tomllib.loads(to_toml(data)) == json.loads(json.dumps(data))
    ranged = scenario_data(make_layout(5, 2), Placement("rim", 3), radio=Radio(range=400.0, certain=250.0))
    assert tomllib.loads(to_toml(ranged)) == json.loads(json.dumps(ranged))
    assert parse_scenario(tomllib.loads(to_toml(ranged))).faults.radio == Radio(range=400.0, certain=250.0)


def test_beacon_results_are_summarised_per_placement_in_the_papers_order() -> None:
    results = [
        Retrieval(layout=i, placement=p.placement, beacons=p.beacons, ok=i % 2 == 0, ticks=100, cause="x")
        for i in range(4)
        for p in PLACEMENTS
    ]
    rows = summarise_beacons(results)
    assert [(r.beacons, r.placement) for r in rows] == [(p.beacons, p.placement) for p in PLACEMENTS]
    assert {r.vision_range for r in rows} == {700.0}  # the shipped scenarios' range by default
    assert all(r.layouts == 4 and r.success_rate == 0.5 and r.causes == {"x": 2} for r in rows)
    assert rows[0].ci95 == (round(wilson(2, 4)[0], 4), round(wilson(2, 4)[1], 4))


def test_beacon_results_at_several_vision_ranges_are_summarised_range_by_range() -> None:
    results = [
        Retrieval(layout=i, placement="diagonal", beacons=2, ok=i < cut, vision_range=v, helped=i == 0)
        for v, cut in ((900.0, 3), (300.0, 1))
        for i in range(4)
    ]
    rows = summarise_beacons(results)
    assert [(r.vision_range, r.successes, r.helped) for r in rows] == [(300.0, 1, 1), (900.0, 3, 1)]
