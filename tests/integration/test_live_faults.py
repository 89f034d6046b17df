"""Faults changed while a fleet runs: `coop world faults|partition|heal` and `coop cmd kill|restart`.

Each change applies at the tick the world's reply names, every receiver's injector and the world's
RF ledger switch there together, and the trace's recorded decisions recompute from the changed plan.
"""

from __future__ import annotations

import json
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import msgspec
import pytest
from fleet import COOP, background_run, registered_run, wait_for

from coop_actors.audit import audit
from coop_actors.audit.from_trace import transcript_of

pytestmark = pytest.mark.integration

SCENARIOS = Path(__file__).resolve().parents[2] / "coop_actors" / "scenarios"


def operator(*args: str) -> tuple[int, str]:
    done = subprocess.run([*COOP, *args], capture_output=True, text=True, timeout=60)
    return done.returncode, done.stdout + done.stderr


def applied_at(*args: str) -> int:
    """Send one operator command that must be accepted; the tick it applies at."""
    code, out = operator(*args)
    assert code == 0 and out.startswith("ok: "), out
    return int(out.split("applies at tick ")[1].split()[0])


@contextmanager
def idle_paper(tmp_path: Path, trace: Path) -> Iterator[tuple[subprocess.Popen[str], list[str]]]:
    """The paper's fleet with no operator commands and no tick limit, traced; its process and --run RUN_ID."""
    text = (SCENARIOS / "paper.toml").read_text()
    scenario = tmp_path / "idle.toml"
    scenario.write_text(text[: text.index("[[commands]]")].replace("max_ticks = 3000", "max_ticks = 100000"))
    with background_run(str(scenario), "--trace", str(trace), workdir=tmp_path / "run") as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")
        yield proc, ["--run", info["run_id"]]


def test_faults_changed_live_switch_every_injector_and_the_ledger_at_one_tick(tmp_path: Path) -> None:
    trace = tmp_path / "live.mcap"
    with idle_paper(tmp_path, trace) as (proc, run):
        lossy = applied_at("world", *run, "faults", "--loss", "1")
        asked = applied_at("cmd", *run, "retrieve", "r3", "Cylinder1")  # every locate request is now lost
        cut = applied_at("world", *run, "partition", "b1/b2,r1,r2,r3", "--ticks", "100000")
        healed = applied_at("world", *run, "heal")
        # Bad ones are refused with the value named, and nothing reaches the world.
        assert operator("world", *run, "partition", "b1/r9")[0] == 2
        code, out = operator("world", *run, "faults", "--loss", "2")
        assert code == 2 and "--loss: 2.0 is outside 0..1" in out
        code, out = operator("cmd", *run, "kill", "r9")
        assert code == 2 and "no creature named 'r9'" in out
        killed = applied_at("cmd", *run, "kill", "r2")
        restarted = applied_at("cmd", *run, "restart", "r2")
        clear = applied_at("world", *run, "faults")
        out, _ = proc.communicate(timeout=180)
    assert lossy <= asked <= cut <= healed <= killed <= restarted <= clear

    doc = json.loads(out.strip().splitlines()[-1])
    assert doc["outcome"] == "done" and [t["status"] for t in doc["tasks"]] == ["done"]
    ev = doc["events"]
    changes = [(e["tick"], e["reason"]) for e in ev if e["kind"] == "faults_changed"]
    assert changes == [
        (lossy, "loss=1 latency=1..1 dup=0 reorder=0"),
        (cut, f"partition {cut}..{cut + 100000}:b1/b2,r1,r2,r3"),
        (healed, "heal"),
        (clear, "loss=0 latency=1..1 dup=0 reorder=0"),
    ]
    lifecycle = ("died", "killed", "restarted")
    assert [(e["kind"], e["tick"]) for e in ev if e["creature"] == "r2" and e["kind"] in lifecycle] == [
        ("killed", killed),
        ("restarted", restarted),
    ]
    assert doc["counters"]["r2"]["inc"] == 2
    # While every link lost everything, r3 located nothing; once the loss is gone it brings Cylinder1 home.
    located = [e["tick"] for e in ev if e["kind"] == "located" and e["creature"] == "r3"]
    assert located and min(located) > clear
    assert [p["start"] for p in doc["faults"]["phases"]] == [lossy, clear]
    assert [(p["start"], p["end"]) for p in doc["faults"]["partitions"]] == [(cut, healed)]
    # The world's ledger recomputed every receiver's decision from the changed plan and found them right.
    assert doc["checks"]["rf_delivery"]["count"] == 0 and doc["checks"]["rf_delivery"]["checked"] > 0

    tr = transcript_of(trace)
    causes = {(d.item.cause, lossy <= d.item.sent_tick < clear) for d in tr.decisions}
    assert ("loss", True) in causes and ("deliver", False) in causes
    assert not [c for c, during in causes if during and c not in ("loss", "partition")]
    assert {k: len(v) for k, v in audit(tr).items() if v} == {}
    # The trace names the plan the run ended with; read with the scenario's own plan, its decisions are wrong.
    tr.scenario = msgspec.structs.replace(tr.scenario, faults=msgspec.structs.replace(tr.plan, phases=[]))
    assert audit(tr)["rf_ledger"]


def test_robot_faults_changed_live_hold_from_their_tick_and_the_audit_recomputes_them(tmp_path: Path) -> None:
    trace = tmp_path / "robot.mcap"
    with idle_paper(tmp_path, trace) as (proc, run):
        # Motors stalled nearly always: r3 cannot finish its retrieve before the faults are cleared.
        faulty = applied_at("world", *run, "faults", "--robot", "stall=0.9,sonar_noise=2", "--robot", "r3:slip=0.3")
        code, out = operator("world", *run, "faults", "--robot", "r9:slip=0.1")
        assert code == 2 and "no creature named 'r9'" in out
        code, out = operator("world", *run, "faults", "--robot", "slip=2")
        assert code == 2 and "slip" in out
        applied_at("cmd", *run, "retrieve", "r3", "Cylinder1")
        clear = applied_at("world", *run, "faults", "--robot", "none")
        out, _ = proc.communicate(timeout=180)
    doc = json.loads(out.strip().splitlines()[-1])
    assert doc["outcome"] == "done"
    ev = doc["events"]
    assert [(e["tick"], e["reason"]) for e in ev if e["kind"] == "faults_changed"] == [
        (faulty, "robot stall=0.9,sonar_noise=2;r3:slip=0.3"),
        (clear, "robot none"),
    ]
    told = [e for e in ev if e["kind"] == "robot_fault"]
    assert told and all(faulty <= e["tick"] < clear for e in told)
    assert any(e["reason"] == "stall" for e in told)
    assert {e["creature"] for e in told if e["reason"] == "slip"} <= {"r3"}
    assert [p["start"] for p in doc["faults"]["robot"]["phases"]] == [faulty, clear]
    # The audit reads the changed plan from the trace: every fault told is the seed's, every one it makes told.
    tr = transcript_of(trace)
    assert {k: len(v) for k, v in audit(tr).items() if v} == {}


def test_a_paused_fleet_holds_its_tick_until_the_operator_lets_it_continue(tmp_path: Path) -> None:
    trace = tmp_path / "pause.mcap"
    with idle_paper(tmp_path, trace) as (proc, run):
        code, out = operator("world", *run, "pause")
        assert code == 0 and "the co-op held after tick" in out, out
        held = int(out.split("held after tick ")[1].split()[0])
        # The world answers while paused, and each answer names the same next tick: none opened meanwhile.
        asked = applied_at("cmd", *run, "retrieve", "r3", "Cylinder1")
        again = applied_at("world", *run, "heal")
        assert asked == again == held + 1
        code, out = operator("world", *run, "continue")
        assert code == 0 and f"goes on from tick {held + 1}" in out, out
        out, _ = proc.communicate(timeout=180)
    doc = json.loads(out.strip().splitlines()[-1])
    assert doc["outcome"] == "done" and [t["status"] for t in doc["tasks"]] == ["done"]
    assert [(e["kind"], e["tick"]) for e in doc["events"] if e["kind"] in ("paused", "resumed")] == [
        ("paused", held),
        ("resumed", held),
    ]
    tr = transcript_of(trace)
    assert sorted(tr.frames) == list(range(1, max(tr.frames) + 1))  # every tick once, the pause in between
    assert {k: len(v) for k, v in audit(tr).items() if v} == {}
