"""Garbage on every key the fleet listens to: nothing dies, every rejection is logged and counted."""

from __future__ import annotations

import json
import signal
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh
from fleet import background_run, descendants_of_run, pid_alive, registered_run, wait_for
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from protocol.codec import tick_codec
from protocol.keys import Keys
from protocol.messages import Tick
from protocol.transport import client_config

# One worker runs the whole file: its tests share a module's fleet (and may read what an earlier one left).
pytestmark = [pytest.mark.integration, pytest.mark.xdist_group("test_fleet_fuzzing")]


class Fleet:
    def __init__(self, proc: Any, info: dict[str, Any], session: zenoh.Session, workdir: Path) -> None:
        self.proc, self.info, self.session, self.workdir = proc, info, session, workdir
        self.keys = Keys(info["run_id"])
        self.ticks: list[int] = []
        self.lock = threading.Lock()
        self.sent = 0

    def on_tick(self, sample: zenoh.Sample) -> None:
        try:
            msg = tick_codec.decode(sample.payload.to_bytes(), self.keys.run_id)
        except Exception:
            return  # our own garbage on the tick key
        if isinstance(msg, Tick):
            with self.lock:
                self.ticks.append(msg.tick)

    def latest(self) -> int:
        with self.lock:
            return max(self.ticks, default=0)


@pytest.fixture(scope="module")
def fleet(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Fleet]:
    workdir = tmp_path_factory.mktemp("fuzz")
    with background_run("swarm", "--max-ticks", "1000000", "--no-trace", workdir=workdir) as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")
        with zenoh.open(client_config([info["endpoint"]])) as session:
            f = Fleet(proc, info, session, workdir)
            sub = session.declare_subscriber(f.keys.tick, f.on_tick)
            wait_for(lambda: f.latest() > 20, 20, "ticks to flow")
            yield f
            sub.undeclare()


def _keys(k: Keys) -> list[str]:
    return [k.tick, k.act("w1"), k.act("w3"), k.rf("w2", "chirp"), k.rf("w4", "help_req"), k.proc, k.trace_world]


ENVELOPE = {"sender": "w2", "inc": 1, "seq": 0, "tick": 5}
crafted = st.one_of(
    st.binary(max_size=300),
    st.builds(
        lambda x: msgspec.msgpack.encode({"type": "chirp", "run": "other-run", **ENVELOPE, "x": x, "y": 0}),
        st.integers(-100, 100),
    ),
    st.builds(
        lambda x: msgspec.msgpack.encode({"type": "chirp", "run": "RUN", **ENVELOPE, "x": x, "y": 0}),
        st.integers(40000, 2**40),
    ),
    st.builds(
        lambda h: msgspec.msgpack.encode({"type": "act", "run": "RUN", **ENVELOPE, "heading": h}),
        st.integers(360, 5000),
    ),
    st.builds(lambda n: b"\x00" * n, st.integers(70_000, 80_000)),
)


# The fuzzing test stops the fleet to read its verdict, so it comes last in the file (xdist_group keeps the order).
def test_junk_operator_commands_get_an_error_reply(fleet: Fleet) -> None:
    for payload in (b"", b"\xff\xfe", msgspec.msgpack.encode({"type": "retrieve", "run": "other-run"})):
        replies = list(fleet.session.get(fleet.keys.cmd, payload=payload, timeout=5))
        answers = [msgspec.msgpack.decode(r.ok.payload.to_bytes()) for r in replies if r.ok is not None]
        assert answers and answers[0]["ok"] is False and answers[0]["error"]


def test_garbage_on_any_key_is_rejected_counted_and_logged_and_kills_no_one(fleet: Fleet) -> None:
    # The puts are hypothesis's; the verdict is this test's own, taken after the last of them (no test order).
    @settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(payload=crafted, key_index=st.integers(0, 6))
    def put_garbage(payload: bytes, key_index: int) -> None:
        payload = payload.replace(b"RUN", fleet.keys.run_id.encode()) if b"RUN" in payload else payload
        fleet.session.put(_keys(fleet.keys)[key_index], payload)
        fleet.sent += 1

    put_garbage()
    assert fleet.sent >= 100
    pids = descendants_of_run(fleet.info["run_id"])
    assert len(pids) >= 7 and all(pid_alive(p) for p in pids)
    now = fleet.latest()
    wait_for(lambda: fleet.latest() > now + 50, 20, "50 more ticks after the fuzzing")
    fleet.proc.send_signal(signal.SIGINT)
    out, _ = fleet.proc.communicate(timeout=60)
    doc = json.loads(out.strip().splitlines()[-1])
    rejected_by_creatures = sum(c["rejected"] for c in doc["counters"].values())
    assert rejected_by_creatures > 0
    assert doc["world"]["rejected"] > 0
    assert all(p["exit_code"] in (0, -signal.SIGTERM) for p in doc["processes"]), doc["processes"]
    logged = sum(
        line.count('"message_rejected"') for log in fleet.workdir.glob("*.log") for line in log.read_text().splitlines()
    )
    assert logged >= rejected_by_creatures + doc["world"]["rejected"]
