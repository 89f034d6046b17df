"""A wall-clock fleet replays exactly: `coop trace replay TRACE` gives its digest, as a lockstep trace's does.

The realtime run is paced by the machine's clock and steered live (faults changed, a beacon killed and
restarted, an object moved, a retrieve), so neither its seed nor its schedule is known beforehand.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from fleet import COOP, background_run, coop, registered_run, wait_for

pytestmark = pytest.mark.integration

DIGESTS = Path(__file__).resolve().parents[1] / "data" / "digests.json"


def replay(trace: Path) -> tuple[int, dict[str, object]]:
    done = subprocess.run([*COOP, "trace", "replay", str(trace), "--json"], capture_output=True, text=True, timeout=120)
    assert done.stdout.strip(), done.stderr[-2000:]
    return done.returncode, json.loads(done.stdout)


def applied(*args: str) -> None:
    done = subprocess.run([*COOP, *args], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0 and done.stdout.startswith("ok: "), done.stdout + done.stderr


def test_a_realtime_run_steered_live_replays_to_its_own_digest_and_its_reproduce_line_says_how(tmp_path: Path) -> None:
    trace = tmp_path / "wall.mcap"
    text = (Path(__file__).resolve().parents[2] / "coop_actors" / "scenarios" / "paper.toml").read_text()
    scenario = tmp_path / "paper.toml"
    scenario.write_text(text)
    # 20 ticks a second: the run lasts long enough for every command below.
    with background_run(str(scenario), "--realtime", "20", "--trace", str(trace), workdir=tmp_path / "run") as run:
        info = wait_for(lambda: registered_run(run.pid), 20, "the run to register")
        on = ["--run", info["run_id"]]
        applied("world", *on, "faults", "--loss", "0.2", "--latency", "1..2")
        applied("cmd", *on, "kill", "b2")
        applied("cmd", *on, "restart", "b2")
        applied("world", *on, "move-object", "Cylinder3", "50", "-100")
        applied("world", *on, "faults", "--loss", "0")
        out, _ = run.communicate(timeout=120)
    doc = json.loads(out.strip().splitlines()[-1])
    kinds = [e["kind"] for e in doc["events"]]
    assert {"faults_changed", "killed", "restarted", "intervention"} <= set(kinds)
    code, again = replay(trace)
    assert again["wall_clock"] is True and again["ticks"] == doc["ticks"]
    assert again["digest"] == again["recorded_digest"] == doc["trace_digest"], again
    assert again["diverged"] is None and again["violations"] == 0 and code == 0
    # A copy of the trace cut at half its length replays to the digest of its last whole tick, and says so.
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(trace.read_bytes()[: trace.stat().st_size // 2])
    code, part = replay(cut)
    assert part["cut_at"] is not None and part["ticks"] == part["recorded_ticks"] <= part["cut_at"]
    assert part["digest"] == part["recorded_digest"] and code == 0, part


def test_a_realtime_runs_text_gives_the_replay_as_its_reproduction(tmp_path: Path) -> None:
    trace = tmp_path / "rt.mcap"
    done = subprocess.run(
        [*COOP, "run", "paper", "--realtime", "40", "--trace", str(trace), "--workdir", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"reproduce: coop trace replay {trace}  (a wall-clock run: its seed alone gives another run)" in done.stdout
    assert "rerun the seed: coop run paper --seed 1 --realtime 40.0" in done.stdout


def test_a_lockstep_fleets_trace_replays_to_the_recorded_digest(tmp_path: Path) -> None:
    trace = tmp_path / "paper.mcap"
    code, doc, err = coop("run", "paper", "--seed", "1", "--trace", str(trace))
    assert code == 0, err[-2000:]
    rc, again = replay(trace)
    recorded = json.loads(DIGESTS.read_text())["paper 1 none"]
    assert rc == 0 and again["wall_clock"] is False
    assert again["digest"] == again["recorded_digest"] == doc["trace_digest"] == recorded
