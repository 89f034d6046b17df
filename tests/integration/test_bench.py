"""`benchmarks/bench_fleet.py --json`: stdout is the JSON document alone, with every figure of each fleet size."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

pytestmark = pytest.mark.integration

BENCH = Path(__file__).resolve().parents[2] / "benchmarks" / "bench_fleet.py"
SMALL = ["--sizes", "4", "--ticks", "80", "--repeat", "1", "--rt-count", "50", "--no-phases", "--bus", "router"]


def bench(*args: str) -> tuple[dict[str, object], str]:
    proc = subprocess.run(
        [sys.executable, str(BENCH), *SMALL, *args, "--json"], capture_output=True, text=True, timeout=300
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout), proc.stderr


@pytest.fixture(scope="module")
def both_buses() -> tuple[dict[str, object], str]:
    """One small fleet on each bus beside its floor, read by every test below that only reads it."""
    return bench("--bus", "router,world")


@pytest.mark.xdist_group("bench_both_buses")  # one worker runs the fixture they share, once
def test_the_json_document_is_all_of_stdout_and_the_human_lines_go_to_stderr(
    both_buses: tuple[dict[str, object], str],
) -> None:
    doc, err = both_buses
    [row] = [r for r in doc["fleets"] if r["bus"] == "router"]  # type: ignore[attr-defined]
    assert "fleet of   4 creature processes" in err and "zero-work lockstep" in err
    assert row["ticks_per_s"] > 0 and row["of_zero_work_floor"] is not None and row["missed_ticks"] == 0
    assert row["cpu_us_per_tick_per_process"] > 0 and row["peak_rss_mb_max"] > 0
    assert row["rf_bytes_carried_per_tick"] == pytest.approx(row["rf_bytes_sent_per_tick"] * 3, rel=0.01)


@pytest.mark.xdist_group("bench_both_buses")  # one worker runs the fixture they share, once
def test_a_radio_range_cuts_the_deliveries_to_the_neighbours_within_it(
    both_buses: tuple[dict[str, object], str],
) -> None:
    [wide] = [r for r in both_buses[0]["fleets"] if r["bus"] == "router"]  # type: ignore[attr-defined]
    near, _ = bench("--no-floor", "--radio", "150:100")
    assert near["fleets"][0]["rf_deliveries_per_tick"] < wide["rf_deliveries_per_tick"]  # type: ignore[index]


def test_coop_bench_runs_the_checkouts_benchmarks_and_refuses_an_unknown_one() -> None:
    from fleet import COOP

    world = subprocess.run(
        [*COOP, "bench", "world", "--sizes", "5", "--ticks", "3", "--json"], capture_output=True, text=True, timeout=120
    )
    assert world.returncode == 0, world.stderr[-2000:]
    [row] = json.loads(world.stdout)["sizes"]
    assert row["creatures"] == 5 and row["same_states"] is True
    unknown = subprocess.run([*COOP, "bench", "nope"], capture_output=True, text=True, timeout=60)
    assert unknown.returncode == 2 and "not one of fleet, paper, world, secure" in unknown.stderr


@pytest.mark.xdist_group("bench_both_buses")  # one worker runs the fixture they share, once
def test_the_world_bus_fleet_is_measured_beside_the_floor_of_its_own_hops(
    both_buses: tuple[dict[str, object], str],
) -> None:
    doc, err = both_buses
    rows = {r["bus"]: r for r in doc["fleets"]}  # type: ignore[attr-defined]
    assert set(rows) == {"router", "world"} and "via the driver's session as router" in err
    floors = {f["bus"]: f["loop"]["ticks_per_s"] for f in doc["floors"]}  # type: ignore[attr-defined]
    for bus, row in rows.items():
        assert row["of_zero_work_floor"] == pytest.approx(row["ticks_per_s"] / floors[bus], abs=0.01)
        assert row["missed_ticks"] == 0


@pytest.fixture(scope="module")
def paper_bench(tmp_path_factory: pytest.TempPathFactory) -> tuple[dict[str, Any], Path]:
    """`coop bench paper` once on both buses, one fleet of it sampled: its document and the profiles' folder."""
    from fleet import COOP

    folder = tmp_path_factory.mktemp("profiles")
    args = ["--repeat", "1", "--floor-ticks", "100", "--profile", str(folder), "--json"]
    proc = subprocess.run([*COOP, "bench", "paper", *args], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return json.loads(proc.stdout), folder


@pytest.mark.xdist_group("bench_paper")  # one worker runs the fixture they share, once
def test_coop_bench_paper_runs_the_paper_fleet_on_both_buses_with_one_digest(
    paper_bench: tuple[dict[str, Any], Path],
) -> None:
    rows = paper_bench[0]["rows"]
    assert [r["bus"] for r in rows] == ["router", "world"]
    recorded = json.loads((Path(__file__).parents[1] / "data" / "digests.json").read_text())["paper 1 none"]
    assert {d for r in rows for d in r["digests"]} == {recorded}
    assert all(r["ticks_per_s"] > 0 and r["floor_ticks_per_s"] > 0 and r["of_floor"] > 0 for r in rows)
    # Beside them, the same seed in one process, and the fleet's period over floor plus in-process (figures, not
    # a speed test: on a loaded machine one run of each can come out either way).
    assert all(r["inproc_ticks_per_s"] > 0 and r["period_over_floor_plus_inproc"] > 0 for r in rows)
    # A creature's CPU while it ticks is part of its whole process's (4 us a tick of slack: both are whole ms).
    assert all(0 < r["creature_ticking_cpu_us_per_tick"] <= r["creature_cpu_us_per_tick"] + 4 for r in rows), rows
    # Beside it, a creature of the floor, which does nothing but answer: it costs less than one that works.
    assert all(0 <= r["floor_creature_cpu_us_per_tick"] < r["creature_ticking_cpu_us_per_tick"] for r in rows), rows


def test_a_realtime_run_under_a_cpu_hog_and_live_commands_explains_every_late_copy_and_violates_nothing() -> None:
    stress = Path(__file__).resolve().parents[2] / "benchmarks" / "wallclock_stress.py"
    proc = subprocess.run(
        [sys.executable, str(stress), "--runs", "1", "--hz", "30", "--hogs", "1", "--no-page"],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=stress.parent,
    )
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "runs with a violation: 0" in proc.stdout and "outcomes: {'done': 1}" in proc.stdout, proc.stdout
    # The live commands reached the world; one sent after the run ended (a loaded machine is slow to send) is refused.
    assert "refused: world faults --loss 0.2" not in proc.stdout and "refused: cmd kill b2" not in proc.stdout


@pytest.mark.xdist_group("bench_paper")  # one worker runs the fixture they share, once
def test_coop_bench_paper_profile_splits_every_processs_cpu_a_tick_and_writes_its_call_tree(
    paper_bench: tuple[dict[str, Any], Path],
) -> None:
    from coop_actors.sampling import KINDS

    prof, folder = paper_bench[0]["profile"], paper_bench[1]
    assert set(prof["roles"]) == {"world", "recorder", "creature (the median of 5)"}
    for role, row in prof["roles"].items():
        shares = [row[k] for k in [*KINDS, "zenoh threads"]]
        assert abs(sum(shares) - 1) < 0.02 and row["cpu_us_per_tick"] > 0, (role, row)
    assert prof["inproc_step_us"] > 0 and prof["creature_over_step"] > 0
    assert "CreatureLoop.step" in (folder / "r1.txt").read_text()  # the call tree of each process
    assert "WorldCore.step_tick" in (folder / "world.txt").read_text()
    assert (folder / "recorder.txt").stat().st_size > 0
