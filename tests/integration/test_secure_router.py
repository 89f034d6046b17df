"""A router on mutual TLS with a run's keys: the run's certificates get in, nothing else does."""

from __future__ import annotations

import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from fleet import COOP, coop

from coop_actors.keys import make_keys
from protocol.transport import client_config, free_port

pytestmark = pytest.mark.integration


@pytest.fixture
def secure_router(tmp_path: Path) -> Iterator[tuple[str, int, Path, Path]]:
    keys, other = tmp_path / "keys", tmp_path / "other"
    make_keys(keys, ["r2", "r3"], ["localhost", "127.0.0.1"])
    make_keys(other, ["r2"], ["localhost", "127.0.0.1"])
    port = free_port("127.0.0.1")
    endpoint = f"tls/127.0.0.1:{port}"
    cmd = [*COOP, "router", "--listen", endpoint, "--zenoh-config", str(keys / "router.json5")]
    with subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL) as router:
        try:
            assert router.stdout is not None and router.stdout.readline().startswith(b"ready")
            yield endpoint, port, keys, other
        finally:
            router.terminate()  # stopped by its own pid
            router.wait(10)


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


def test_a_secure_run_refuses_a_keys_folder_that_lacks_a_role() -> None:
    code, _doc, err = coop("run", "paper", "--secure", "/nonexistent-keys", "--no-trace", check_json=False)
    assert code == 2 and "no router.key" in err
