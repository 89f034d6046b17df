"""The fleet runtime over real processes and real Zenoh on loopback."""

from __future__ import annotations

import json
import os
import signal
import socket
import threading
import time
from pathlib import Path

import pytest
from fleet import background_run, coop, descendants_of_run, pid_alive, registered_run, wait_for

pytestmark = pytest.mark.integration


def test_a_lossy_duplicating_fleet_delivers_every_message_at_its_due_tick_or_records_it_dropped() -> None:
    code, doc, err = coop(
        "run",
        "swarm",
        "--seed",
        "3",
        "--loss",
        "0.3",
        "--latency",
        "1..3",
        "--dup",
        "0.2",
        "--max-ticks",
        "300",
        "--no-trace",
    )
    assert code == 0, err
    assert doc["ticks"] == 300
    rf = doc["checks"]["rf_delivery"]
    assert rf["violations"] == [], rf["violations"][:5]
    totals = {
        k: sum(c[k] for c in doc["counters"].values())
        for k in ("rf_sent", "rf_dropped", "rf_duplicated", "rf_delivered", "rf_missing", "rejected")
    }
    assert totals["rf_sent"] > 100
    assert rf["checked"] == totals["rf_sent"] * 4, "every (message, receiver) pair was audited"
    assert totals["rf_dropped"] > 0 and totals["rf_duplicated"] > 0
    assert totals["rf_missing"] == 0, "the bus itself lost messages the manifest named"
    assert all(c["missed_ticks"] == 0 for c in doc["counters"].values())


def test_the_same_seed_gives_the_same_digest_and_another_seed_another() -> None:
    args = ("run", "swarm", "--loss", "0.2", "--latency", "1..3", "--max-ticks", "200", "--no-trace")
    _, a, _ = coop(*args, "--seed", "1")
    _, b, _ = coop(*args, "--seed", "1")
    _, c, _ = coop(*args, "--seed", "2")
    assert a["trace_digest"] == b["trace_digest"]
    assert a["trace_digest"] != c["trace_digest"]
    assert a["run_id"] != b["run_id"]


def test_the_peer_bus_and_exec_spawning_give_the_same_run_as_the_default() -> None:
    args = ("run", "paper", "--seed", "1", "--loss", "0.2", "--latency", "1..3", "--no-trace")
    runs = {how: coop(*args, *how) for how in [(), ("--bus", "peer"), ("--spawn", "exec")]}
    digests = {how: doc["trace_digest"] for how, (_, doc, _) in runs.items()}
    assert all(code == 0 for code, _, _ in runs.values()), {h: e[-1000:] for h, (_, _, e) in runs.items()}
    assert len(set(digests.values())) == 1, digests
    # Creatures leaving after the run's end are not reported as deaths, however their tokens and byes race.
    assert [e for _, doc, _ in runs.values() for e in doc["events"] if e["kind"] == "died"] == []
    _, peer_doc, _ = runs[("--bus", "peer")]
    assert peer_doc["ticks"] == runs[()][1]["ticks"]
    assert all(p["exit_code"] == 0 for p in peer_doc["processes"])


@pytest.mark.parametrize("bus", ["world", "router"])
def test_a_scheduled_kill_and_restart_do_not_hang_the_barrier(tmp_path: Path, bus: str) -> None:
    scenario = tmp_path / "kill.toml"
    from coop_actors.scenarios import builtin_names  # noqa: F401  (the package is importable)

    base = (Path(__file__).parents[2] / "coop_actors" / "scenarios" / "swarm.toml").read_text()
    scenario.write_text(
        base.replace("max_ticks = 400", "max_ticks = 300")
        + '\n[faults]\nloss = 0.1\n\n[[faults.kills]]\ncreature = "w2"\ntick = 100\nrestart = 180\n'
    )
    code, doc, err = coop("run", str(scenario), "--seed", "5", "--no-trace", "--bus", bus)
    assert code == 0, err
    kinds = [(e["kind"], e["creature"], e["tick"]) for e in doc["events"] if e["kind"] in ("killed", "restarted")]
    assert kinds == [("killed", "w2", 100), ("restarted", "w2", 180)]
    assert doc["counters"]["w2"]["inc"] == 2
    assert doc["ticks"] == 300
    assert doc["checks"]["rf_delivery"]["violations"] == []
    killed = [p for p in doc["processes"] if p["name"] == "w2.1"]
    assert killed and killed[0]["exit_code"] == -signal.SIGKILL


def test_a_creature_killed_from_outside_is_dropped_from_the_barrier_within_a_second(tmp_path: Path) -> None:
    import zenoh

    from protocol.codec import tick_codec
    from protocol.keys import Keys
    from protocol.messages import Tick
    from protocol.transport import client_config

    with background_run("swarm", "--max-ticks", "200000", "--no-trace", workdir=tmp_path) as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")
        run_id = info["run_id"]
        rosters: list[tuple[float, int, list[str]]] = []
        lock = threading.Lock()

        def on_tick(sample: zenoh.Sample) -> None:
            msg = tick_codec.decode(sample.payload.to_bytes(), run_id)
            if isinstance(msg, Tick):
                with lock:
                    rosters.append((time.monotonic(), msg.tick, list(msg.roster)))

        with zenoh.open(client_config([info["endpoint"]])) as session:
            sub = session.declare_subscriber(Keys(run_id).tick, on_tick)
            wait_for(lambda: len(rosters) > 50, 20, "ticks to flow")
            victim = wait_for(
                lambda: [
                    p
                    for p in descendants_of_run(run_id)
                    if "--name w4" in Path(f"/proc/{p}/cmdline").read_bytes().replace(b"\0", b" ").decode()
                ],
                5,
                "w4's pid",
            )[0]
            os.kill(victim, signal.SIGKILL)
            killed_at = time.monotonic()
            first_without = wait_for(
                lambda: next((r for r in list(rosters) if r[0] > killed_at and "w4" not in r[2]), None),
                5,
                "a tick without w4",
            )
            ticks_after = wait_for(
                lambda: [r for r in list(rosters) if r[0] > first_without[0]][20:], 10, "20 more ticks"
            )
            sub.undeclare()
        assert first_without[0] - killed_at < 1.0
        assert ticks_after
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    doc = json.loads(out.strip().splitlines()[-1])
    assert doc["counters"]["w4"]["missed_ticks"] <= 1


def _listening(endpoint: str) -> bool:
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    with socket.socket() as s:
        s.settimeout(0.5)
        return s.connect_ex((host, int(port))) == 0


def test_ctrl_c_leaves_no_child_process_and_no_listening_port(tmp_path: Path) -> None:
    with background_run("swarm", "--max-ticks", "200000", "--no-trace", workdir=tmp_path) as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")
        children = wait_for(
            lambda: (
                [p for p in descendants_of_run(info["run_id"]) if p != proc.pid][6:]
                and descendants_of_run(info["run_id"])
            ),
            20,
            "the fork server, world and 5 creatures",
        )
        assert _listening(info["endpoint"])
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    assert proc.returncode != 0
    assert [p for p in children if p != proc.pid and pid_alive(p)] == []
    assert descendants_of_run(info["run_id"]) == []
    assert not _listening(info["endpoint"])


@pytest.mark.parametrize(("bus", "processes"), [("world", 7), ("router", 8)])
def test_a_launcher_killed_by_sigkill_leaves_no_process_behind(tmp_path: Path, bus: str, processes: int) -> None:
    with background_run("swarm", "--max-ticks", "200000", "--no-trace", "--bus", bus, workdir=tmp_path) as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")

        def whole_fleet() -> list[int]:
            # fork server, world and 5 creatures besides the launcher, and on the router bus the router
            pids = [p for p in descendants_of_run(info["run_id"]) if p != proc.pid]
            return pids if len(pids) >= processes else []

        fleet = wait_for(whole_fleet, 20, f"the fleet's {processes} processes")
        proc.kill()  # no handler runs: only the kernel's parent-death signals can clean up
        proc.wait(30)
        wait_for(lambda: not any(pid_alive(p) for p in fleet), 10, "every process of the fleet to die")
    # And any process the fork server was starting as the launcher died (the recorder, say) is gone too.
    wait_for(lambda: descendants_of_run(info["run_id"]) == [], 10, "no process of the run to be left")
    wait_for(lambda: not _listening(info["endpoint"]), 5, "the port the run listened on to close")


def test_a_bad_scenario_field_exits_2_naming_the_field(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "bad"\nradius = 100\n[[creatures]]\nname = "w1"\nkind = "wanderer"\nx = "left"\ny = 0\n')
    code, _, err = coop("run", str(bad), "--no-trace", check_json=False)
    assert code == 2
    assert "creatures[0].x" in err


def test_a_bad_latency_option_exits_2_naming_the_option() -> None:
    code, _, err = coop("run", "swarm", "--latency", "3..1", check_json=False)
    assert code == 2
    assert "--latency" in err


def test_realtime_mode_ticks_on_the_wall_clock_without_waiting_for_stragglers() -> None:
    code, doc, err = coop("run", "swarm", "--realtime", "100", "--max-ticks", "150", "--no-trace")
    assert code == 0, err
    assert doc["ticks"] == 150
    assert 80 <= doc["timing"]["ticks_per_s"] <= 105
    assert sum(c["rf_delivered"] for c in doc["counters"].values()) > 0


def test_a_shipped_zenoh_config_file_runs_the_same_fleet() -> None:
    config = Path(__file__).parents[2] / "deploy" / "zenoh" / "client.json5"
    code, doc, err = coop("run", "swarm", "--max-ticks", "100", "--no-trace", "--zenoh-config", str(config))
    assert code == 0, err
    assert doc["ticks"] == 100
    _, plain, _ = coop("run", "swarm", "--max-ticks", "100", "--no-trace")
    assert doc["trace_digest"] == plain["trace_digest"]
