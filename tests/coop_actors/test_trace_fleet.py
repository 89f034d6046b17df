"""Traces of real fleets: `coop run ... --trace`, then `coop trace` on the file; a recorder killed mid-run."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest

from coop_actors.trace.explain import why
from coop_actors.trace.lost import lost
from coop_actors.trace.query import info
from coop_actors.trace.reader import TraceError, TraceReader

pytestmark = pytest.mark.integration

COOP = [sys.executable, "-m", "coop_actors"]


def _require_record_command() -> None:
    # The launcher starts `coop record`; without it every traced run fails. Say so instead of skipping.
    probe = subprocess.run([*COOP, "record", "--help"], capture_output=True, timeout=60)
    if probe.returncode != 0:
        pytest.fail("`coop record` is not wired into coop_actors/cli.py (add_record_parser / ROLE_COMMANDS)")


def coop_run(*args: str, timeout: float = 240) -> dict[str, Any]:
    _require_record_command()
    p = subprocess.run([*COOP, "run", *args, "--json"], capture_output=True, timeout=timeout, text=True)
    assert p.stdout.strip(), p.stderr[-2000:]
    doc: dict[str, Any] = json.loads(p.stdout)
    return doc


def coop_trace(*args: str) -> str:
    p = subprocess.run([*COOP, "trace", *args], capture_output=True, timeout=120, text=True)
    assert p.returncode == 0, p.stderr[-2000:]
    return p.stdout


def test_a_traced_swarm_run_records_one_world_frame_per_tick_and_every_act(tmp_path: Path) -> None:
    path = tmp_path / "swarm.mcap"
    doc = coop_run("swarm", "--max-ticks", "300", "--loss", "0.2", "--trace", str(path))
    assert doc["outcome"] != "error" and doc["trace"] == str(path)
    with TraceReader(str(path)) as r:
        facts = info(r)
        assert r.complete
    assert facts["ticks"] == facts["frames"] == doc["ticks"] == 300
    assert facts["channels"]["/world/scene"] == 300
    for name in doc["counters"]:
        assert facts["senders"][name]["act"] >= 300, name
    assert json.loads(coop_trace("info", str(path), "--json"))["run"] == doc["run_id"]


def test_lost_under_30_percent_loss_matches_the_runs_json_counters_exactly(tmp_path: Path) -> None:
    path = tmp_path / "lossy.mcap"
    doc = coop_run("paper", "--seed", "1", "--loss", "0.3", "--trace", str(path))
    out = json.loads(coop_trace("lost", str(path), "--json"))
    ck = out["check"]
    assert ck["equal"], ck
    for name, c in doc["counters"].items():
        row = ck["per_incarnation"][f"{name}.{c['inc']}"]
        # a message sent at the last tick may reach it before its bye or not: the seed gives what it may add
        assert row["trace"] <= c["rf_dropped"] <= row["trace"] + row.get("after_last_act", 0), (name, c, row)
    kinds = set(out["counts"]["by_kind"])
    assert kinds & {"locate_req", "locate_reply", "help_req", "help_claim"}, kinds
    assert all(d["cause"] in ("loss", "partition") for d in out["dropped"])
    text = coop_trace("lost", str(path))
    assert "(equal)" in text and "(consistent)" in text and "loss" in text


def test_the_paper_run_explains_r3_s_stuck_episode_and_the_help_from_r2(tmp_path: Path) -> None:
    path = tmp_path / "p.mcap"
    doc = coop_run("paper", "--seed", "1", "--trace", str(path))
    assert doc["outcome"] == "done", doc.get("tasks")
    with TraceReader(str(path)) as r:
        out = why(r, "r3")
    kinds = [e["kind"] for e in out["events"]]
    assert "stuck" in kinds and "help_requested" in kinds
    episode = out["help_episodes"][0]
    assert episode["owner"] == "r3" and "r2" in episode["claims"]
    text = coop_trace("why", str(path), "r3")
    assert "stuck" in text and "r2" in text
    gif = tmp_path / "p.gif"
    assert "pictures" in coop_trace("render", str(path), "--out", str(gif), "--every", "20")
    assert gif.stat().st_size > 10_000


def _descendants(pid: int) -> list[int]:
    """Children, grandchildren and so on (a fleet's processes are the launcher's fork server's children)."""
    parent_of: dict[int, int] = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/stat") as f:
                parent_of[int(entry)] = int(f.read().rsplit(")", 1)[1].split()[1])
        except OSError:
            continue
    found, frontier = [], [pid]
    while frontier:
        kids = [p for p, pp in parent_of.items() if pp in frontier]
        found += kids
        frontier = kids
    return found


def _cmdline(pid: int) -> str:
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return f.read().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def _frames_readable(path: Path) -> int:
    """World frames a reader finds in the trace being written now (0 before the first chunk is out)."""
    if not path.exists() or path.stat().st_size == 0:
        return 0
    try:
        with TraceReader(str(path)) as r:
            return int(info(r)["frames"])
    except TraceError:
        return 0


def test_a_recorder_killed_mid_run_leaves_a_trace_that_coop_trace_still_reads(tmp_path: Path) -> None:
    _require_record_command()
    work = tmp_path / "run"
    path = tmp_path / "killed.mcap"
    launcher = subprocess.Popen(
        [*COOP, "run", "swarm", "--max-ticks", "2500", "--workdir", str(work), "--trace", str(path), "--json"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        recorder = None
        deadline = time.monotonic() + 60
        while recorder is None and time.monotonic() < deadline:
            recorder = next((c for c in _descendants(launcher.pid) if " record " in _cmdline(c)), None)
            time.sleep(0.1)
        assert recorder is not None, "no recorder child found"
        # Kill it once a complete chunk of frames can be read back, however far the writer has got.
        while time.monotonic() < deadline and _frames_readable(path) == 0:
            time.sleep(0.2)
        os.kill(recorder, signal.SIGKILL)
        out, err = launcher.communicate(timeout=240)
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
        for pipe in (launcher.stdout, launcher.stderr):
            if pipe is not None:
                pipe.close()
    doc = json.loads(out)
    assert doc["ticks"] > 0, err[-2000:]
    with TraceReader(str(path)) as r:
        assert not r.complete
        facts = info(r)
        assert 0 < facts["frames"] < doc["ticks"]
        assert lost(r)["counts"]["dropped"] == 0  # swarm without faults
    assert (work / "recorder.log").exists()
    assert "frames" in coop_trace("info", str(path))
