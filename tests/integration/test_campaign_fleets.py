"""Campaigns over real fleets: results and plots, resume after an interrupt, replay, shrinking a broken schedule."""

from __future__ import annotations

import json
import signal
import subprocess
from pathlib import Path
from typing import Any

import msgspec
import pytest
from fleet import COOP, coop, wait_for

from coop_actors.audit import CHECKERS
from coop_actors.campaign.beacons import Placement, make_layout, scenario_data, to_toml
from coop_actors.campaign.inproc import run_inproc
from coop_actors.campaign.records import read_results
from coop_actors.scenarios import resolve_scenario
from protocol.faults import FaultPlan

# One worker runs the whole file: its tests share a module's fleet (and may read what an earlier one left).
pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("test_campaign_fleets")]

SHORT = ("--max-ticks", "300", "--workers", "2")
CUT_OFF = "0..400:b1,b2/r1,r2,r3"  # every beacon on one side, every retriever on the other, for the whole run


def faults(*args: str, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COOP, "faults", *args], capture_output=True, text=True, timeout=timeout)


def lines(path: Path) -> list[dict[str, Any]]:
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


@pytest.fixture(scope="module")
def campaign(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, subprocess.CompletedProcess[str]]:
    out = tmp_path_factory.mktemp("campaign")
    return out, faults("paper", "--seeds", "1..2", "--loss", "0,0.3", *SHORT, "--out", str(out), "--json")


def test_a_four_run_campaign_writes_four_checked_lines_a_summary_and_plots(campaign: tuple[Path, Any]) -> None:
    out, proc = campaign
    assert proc.returncode == 0, proc.stderr[-2000:]
    records = lines(out / "results.jsonl")
    assert len(records) == 4 and len({r["key"] for r in records}) == 4
    assert {(r["settings"]["loss"], r["seed"]) for r in records} == {(0.0, 1), (0.0, 2), (0.3, 1), (0.3, 2)}
    assert len({r["run_id"] for r in records}) == 4, "every run is its own fleet"
    for r in records:
        # The world's and the liveness checkers (9), then every ground-truth one read from the trace.
        checkers = [v["checker"] for v in r["verdicts"]]
        assert len(checkers) == 9 + len(CHECKERS) and {c.name for c in CHECKERS} <= set(checkers)
        assert r["trace_digest"] and r["reproduce"].startswith("coop run paper --seed")
    typed = read_results(out / "results.jsonl")
    assert typed.unreadable == 0 and [r.key for r in typed.records] == [r["key"] for r in records]
    assert all(r.run_class == ("ok" if r.ok else "bug") and r.reproducible for r in typed.records)
    per_setting = [json.loads(line) for line in proc.stdout.splitlines()]
    assert [(s["loss"], s["runs"]) for s in per_setting] == [(0.0, 2), (0.3, 2)]
    assert all({"success_rate", "failures", "ci95", "latency"} <= set(s) for s in per_setting)
    assert (out / "summary.csv").read_text().count("\n") == 3
    for png in ("success_vs_loss.png", "ticks_to_finish.png", "failures_by_run.png"):
        assert (out / png).stat().st_size > 1000, png
    assert sorted(p.stem for p in (out / "traces").glob("*.mcap")) == sorted(r["key"] for r in records)


def test_replay_reruns_a_recorded_run_to_the_same_digest(campaign: tuple[Path, Any]) -> None:
    out, _ = campaign
    record = lines(out / "results.jsonl")[3]
    proc = faults("replay", str(out), record["key"])
    assert proc.returncode == 0, proc.stdout + proc.stderr[-2000:]
    assert f"recorded digest {record['trace_digest']}" in proc.stdout
    assert f"replayed digest {record['trace_digest']}" in proc.stdout


def test_an_interrupted_campaign_loses_no_finished_run_and_resume_runs_only_the_rest(tmp_path: Path) -> None:
    args = ["faults", "paper", "--seeds", "1..4", "--loss", "0,0.3", *SHORT, "--out", str(tmp_path)]
    results = tmp_path / "results.jsonl"
    # First a Ctrl-C after the first finished run, then a SIGKILL of the resumed campaign after one more.
    for sig in (signal.SIGINT, signal.SIGKILL):
        want = len(lines(results)) + 1
        resume = ["--resume"] if results.exists() else []
        proc = subprocess.Popen([*COOP, *args, *resume], stderr=subprocess.PIPE, text=True)
        try:
            wait_for(lambda want=want: len(lines(results)) >= want, 120, f"{want} finished runs in results.jsonl")
            proc.send_signal(sig)
            _, err = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert proc.returncode != 0
        if sig == signal.SIGINT:
            assert "--resume" in err, err[-1000:]
        text = results.read_text()
        assert text.endswith("\n") and all(json.loads(line) for line in text.splitlines()), "no torn line"
    before = len(lines(results))
    assert before < 8
    code, _, err = coop(*args, "--resume", check_json=False)
    assert code == 0, err[-2000:]
    keys = [r["key"] for r in lines(results)]
    assert len(keys) == 8 and len(set(keys)) == 8
    assert f"{before} already done" in err


def test_a_partition_cutting_off_every_beacon_fails_by_name_and_shrinks_to_the_partition(tmp_path: Path) -> None:
    schedule = ["--loss", "0.1", "--partition", CUT_OFF, "--kill", "r2@50"]
    proc = faults("paper", "--seeds", "1", *schedule, "--max-ticks", "400", "--out", str(tmp_path))
    assert proc.returncode == 0, proc.stderr[-2000:]
    [record] = lines(tmp_path / "results.jsonl")
    assert not record["ok"]
    assert [(f["creature"], f["cause"]) for f in record["failures"]] == [("r3", "cut_off_from_beacons")]
    assert "cut_off_from_beacons" in proc.stdout
    shrunk = faults("shrink", str(tmp_path), "0", "--json")
    assert shrunk.returncode == 0, shrunk.stderr[-2000:]
    doc = json.loads(shrunk.stdout)
    assert (doc["faults_before"], doc["faults_after"]) == (3, 1)
    assert doc["smallest"] == f"coop run paper --seed 1 --partition {CUT_OFF} --max-ticks 400"
    assert len(doc["smallest"]) < len(doc["original"])


def test_the_in_process_engine_gives_a_fleets_digest(tmp_path: Path) -> None:
    layout = tmp_path / "layout.toml"
    layout.write_text(to_toml(scenario_data(make_layout(1, 3), Placement("rim", 3))))
    for scenario, seed in (("paper", 2), (str(layout), 4)):
        _, doc, err = coop(
            "run",
            scenario,
            "--seed",
            str(seed),
            "--loss",
            "0.2",
            "--latency",
            "1..3",
            "--max-ticks",
            "400",
            "--no-trace",
        )
        assert doc, err[-2000:]
        sc = msgspec.structs.replace(
            resolve_scenario(scenario), faults=FaultPlan(loss=0.2, latency=(1, 3)), max_ticks=400
        )
        assert run_inproc(sc, seed).trace_digest == doc["trace_digest"], scenario


def test_the_beacon_experiment_prints_one_object_per_vision_range_and_placement_and_plots_it(tmp_path: Path) -> None:
    args = ("--layouts", "3", "--vision-ranges", "700,400", "--out", str(tmp_path), "--json")
    proc = faults("beacons", *args, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    order = [(2, "diagonal"), (2, "side"), (2, "random"), (1, "rim"), (3, "rim"), (4, "rim"), (4, "random")]
    assert [(r["vision_range"], r["beacons"], r["placement"]) for r in rows] == [
        (v, b, p) for v in (400.0, 700.0) for b, p in order
    ]
    assert all(r["layouts"] == 3 and 0.0 <= r["success_rate"] <= 1.0 for r in rows)
    assert len(lines(tmp_path / "beacons.jsonl")) == 42
    assert (tmp_path / "beacons.png").stat().st_size > 1000


def test_the_maps_experiment_runs_both_navigations_on_the_same_layouts_and_writes_its_table_and_plot(
    tmp_path: Path,
) -> None:
    args = ("--layouts", "2", "--losses", "0,0.4", "--out", str(tmp_path), "--json")
    proc = faults("maps", *args, timeout=180)
    assert proc.returncode == 0, proc.stderr[-2000:]
    rows = [json.loads(line) for line in proc.stdout.splitlines()]
    # layout 0 has no mischief, layout 1 has: four conditions, each reactive then map
    keys = [(r["mischief"], r["loss"], r["navigation"]) for r in rows]
    assert keys == [(m, loss, nav) for m in (False, True) for loss in (0.0, 0.4) for nav in ("reactive", "map")]
    assert all(r["runs"] == 1 and r["violations"] == 0 and r["state_bytes"][0] > 0 for r in rows)
    runs = lines(tmp_path / "maps.jsonl")
    assert len(runs) == 8 and {r["layout"] for r in runs} == {0, 1}
    assert all(r["plans"] == 0 for r in runs if r["navigation"] == "reactive")
    assert (tmp_path / "maps.png").stat().st_size > 1000 and (tmp_path / "maps.csv").exists()
    paired = (tmp_path / "maps_paired.csv").read_text().splitlines()
    assert paired[0].startswith("loss,robot,mischief,layouts,map_only") and len(paired) == 5
    again = faults("maps", "--report", "--out", str(tmp_path), "--json")
    assert again.returncode == 0 and [json.loads(line) for line in again.stdout.splitlines()] == rows
    assert "8 retrievals summarised again" in again.stderr
    bad = faults("maps", "--losses", "1.5", "--out", str(tmp_path))
    assert bad.returncode == 2 and "--losses" in bad.stderr
