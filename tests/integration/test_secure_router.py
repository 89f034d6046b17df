"""A router on mutual TLS with a run's keys: the run's certificates get in, nothing else does."""

from __future__ import annotations

import json
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from fleet import COOP, background_run, coop, registered_run, router_on_free_port, wait_for

from coop_actors.keys import make_keys
from protocol.transport import client_config

pytestmark = pytest.mark.integration
SCENARIOS = Path(__file__).parents[2] / "coop_actors" / "scenarios"


@pytest.fixture
def secure_router(tmp_path: Path) -> Iterator[tuple[str, int, Path, Path]]:
    keys, other = tmp_path / "keys", tmp_path / "other"
    make_keys(keys, ["r2", "r3"], ["localhost", "127.0.0.1"])
    make_keys(other, ["r2"], ["localhost", "127.0.0.1"])
    config = str(keys / "router.json5")
    with router_on_free_port(lambda ep: [*COOP, "router", "--listen", ep, "--zenoh-config", config], "tls") as (
        _,
        endpoint,
    ):
        yield endpoint, int(endpoint.rsplit(":", 1)[1]), keys, other


def _opens(conf: zenoh.Config) -> bool:
    try:
        with zenoh.open(conf):
            return True
    except zenoh.ZError:
        return False


def test_two_creatures_with_the_runs_certificates_talk_through_the_tls_router(
    secure_router: tuple[str, int, Path, Path],
) -> None:
    endpoint, _port, keys, _other = secure_router
    got: list[bytes] = []
    with (
        zenoh.open(client_config([endpoint], str(keys / "r2.json5"))) as r2,
        zenoh.open(client_config([endpoint], str(keys / "r3.json5"))) as r3,
    ):
        sub = r3.declare_subscriber("coop/t/rf/r2", lambda s: got.append(s.payload.to_bytes()))
        deadline = time.monotonic() + 10
        while not got and time.monotonic() < deadline:
            r2.put("coop/t/rf/r2", b"chirp")  # until the subscription has reached the router
            time.sleep(0.05)
        sub.undeclare()  # type: ignore[no-untyped-call]
    assert got and got[0] == b"chirp"


def test_the_router_refuses_no_certificate_another_authoritys_certificate_and_plain_tcp(
    secure_router: tuple[str, int, Path, Path],
) -> None:
    endpoint, port, _keys, other = secure_router
    assert not _opens(client_config([endpoint]))
    assert not _opens(client_config([endpoint], str(other / "r2.json5")))
    assert not _opens(client_config([f"tcp/127.0.0.1:{port}"]))


def test_a_secure_run_on_its_keys_gives_the_insecure_runs_digest(tmp_path: Path) -> None:
    keys = tmp_path / "keys"
    subprocess.run([*COOP, "keys", "paper", "--out", str(keys)], check=True, capture_output=True, timeout=60)
    trace = tmp_path / "secure.mcap"
    code, secure, err = coop("run", "paper", "--seed", "1", "--secure", str(keys), "--trace", str(trace))
    assert code == 0, err
    assert "secure run: the router listens on tls/127.0.0.1:" in err
    code, plain, err = coop("run", "paper", "--seed", "1", "--no-trace")
    assert code == 0, err
    assert secure["trace_digest"] == plain["trace_digest"]
    assert trace.stat().st_size > 10_000  # the recorder got in on its own certificate


def test_a_secure_run_refuses_a_missing_or_unsafe_key_file_by_name_with_exit_code_2(tmp_path: Path) -> None:
    code, _doc, err = coop("run", "paper", "--secure", str(tmp_path / "none"), "--no-trace", check_json=False)
    assert code == 2 and f"{tmp_path / 'none' / 'ca.pem'}: no such file" in err
    keys = tmp_path / "keys"
    make_keys(keys, ["b1", "b2", "r1", "r2", "r3"], ["127.0.0.1"])
    (keys / "r2.key").chmod(0o644)
    code, _doc, err = coop("run", "paper", "--secure", str(keys), "--no-trace", check_json=False)
    assert code == 2 and f"{keys / 'r2.key'}: mode 0644" in err


def test_operator_commands_to_a_secure_run_go_on_the_operators_certificate_only(tmp_path: Path) -> None:
    keys, other = tmp_path / "keys", tmp_path / "other"
    make_keys(keys, ["b1", "b2", "r1", "r2", "r3"], ["127.0.0.1"])
    make_keys(other, ["b1", "b2", "r1", "r2", "r3"], ["127.0.0.1"])
    text = (SCENARIOS / "paper.toml").read_text()
    scenario = tmp_path / "idle.toml"
    scenario.write_text(text[: text.index("[[commands]]")].replace("max_ticks = 3000", "max_ticks = 100000"))
    with background_run(str(scenario), "--no-trace", "--secure", str(keys), workdir=tmp_path / "run") as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")
        run = ["--run", info["run_id"]]
        # Another authority's operator certificate is refused at the handshake: nothing reaches the world.
        refused = _operator("cmd", *run, "--secure", str(other), "retrieve", "r3", "Cylinder1")
        assert refused.returncode == 1 and "cannot reach run" in refused.stderr, refused.stderr
        # The run registered its keys folder, so the command finds the operator's certificate by itself.
        go = _operator("cmd", *run, "retrieve", "r3", "Cylinder1")
        assert go.returncode == 0 and go.stdout.startswith("ok"), go.stdout + go.stderr
        out, _ = proc.communicate(timeout=120)
    doc = json.loads(out.strip().splitlines()[-1])
    assert [(t["creature"], t["target"], t["status"]) for t in doc["tasks"]] == [("r3", "Cylinder1", "done")]
    assert (tmp_path / "run" / "policy.json").is_file()  # the policy its router enforced


def _operator(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*COOP, *args], capture_output=True, text=True, timeout=60)


def test_a_secure_campaign_runs_every_fleet_on_the_keys_with_the_insecure_digests(tmp_path: Path) -> None:
    keys, out = tmp_path / "keys", tmp_path / "out"
    make_keys(keys, ["b1", "b2", "r1", "r2", "r3"], ["127.0.0.1"])
    cmd = [*COOP, "faults", "paper", "--seeds", "1", "--secure", str(keys), "--no-trace", "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    [record] = [json.loads(line) for line in (out / "results.jsonl").read_text().splitlines()]
    code, plain, err = coop("run", "paper", "--seed", "1", "--no-trace")
    assert code == 0, err
    assert record["trace_digest"] == plain["trace_digest"] and record["ok"] is True
    assert json.loads((out / "campaign.json").read_text())["secure"] == str(keys)
    inproc = subprocess.run([*cmd, "--engine", "inproc"], capture_output=True, text=True, timeout=60)
    assert inproc.returncode == 2 and "no bus to secure" in inproc.stderr
    # Keys whose router certificate names another host fail every session's handshake: the runs did use them.
    wrong = tmp_path / "wrong"
    make_keys(wrong, ["b1", "b2", "r1", "r2", "r3"], ["10.9.9.9"])
    cmd[cmd.index(str(keys))] = str(wrong)
    cmd[cmd.index(str(out))] = str(tmp_path / "out-wrong")
    subprocess.run(cmd, capture_output=True, text=True, timeout=180)
    [failed] = [json.loads(line) for line in (tmp_path / "out-wrong" / "results.jsonl").read_text().splitlines()]
    assert failed["ok"] is False and failed["ticks"] == 0
