"""The recorder process over a real Zenoh router: lossless at full speed, and a readable file after SIGKILL."""

from __future__ import annotations

import asyncio
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from contextlib import ExitStack
from pathlib import Path
from typing import Any

import msgspec
import pytest
from fleet import router_on_free_port
from helpers.synthetic import SynthOptions, key_of, synthetic_scenario, synthetic_traffic

from coop_actors.trace.channels import topic_of
from coop_actors.trace.lost import lost
from coop_actors.trace.query import info
from coop_actors.trace.reader import TraceError, TraceReader
from coop_actors.trace.recorder import TIMER_S
from coop_actors.trace.writer import FLUSH_S
from protocol.codec import encode
from protocol.faults import FaultPlan
from protocol.keys import Keys
from protocol.transport import Bus, client_config

pytestmark = pytest.mark.integration

PY = [sys.executable, "-m"]
SCHEDULING_S = 0.25  # how late a loaded 2-core machine may run the recorder's timer


def _ready(proc: subprocess.Popen[bytes], what: str, timeout: float = 15.0) -> None:
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout
    line = b""
    while time.monotonic() < deadline and not line:
        line = proc.stdout.readline()
    assert line.startswith(b"ready"), f"{what} did not say ready: {line!r}"


def _router() -> Any:
    return router_on_free_port(lambda endpoint: [*PY, "coop_actors", "router", "--listen", endpoint])


class Rig:
    """A recorder for one synthetic run, with a router of its own unless given one; stopped by their own pids."""

    def __init__(self, tmp: Path, opts: SynthOptions, endpoint: str | None = None) -> None:
        self.opts = opts
        self.out = tmp / "trace.mcap"
        scenario = tmp / "scenario.json"
        scenario.write_bytes(msgspec.json.encode(synthetic_scenario(opts)))
        self._router = ExitStack()
        if endpoint is None:
            _proc, endpoint = self._router.enter_context(_router())
        self.endpoint = endpoint
        self.log = open(tmp / "recorder.log", "wb")  # noqa: SIM115
        self.recorder = subprocess.Popen(
            [
                *PY,
                "coop_actors.trace",
                "record",
                "--run-id",
                opts.run_id,
                "--scenario",
                str(scenario),
                "--seed",
                str(opts.seed),
                "--connect",
                self.endpoint,
                "--out",
                str(self.out),
            ],
            stdout=subprocess.PIPE,
            stderr=self.log,
        )
        _ready(self.recorder, "recorder")

    def stop(self) -> None:
        for p in (self.recorder,):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(5)
                except subprocess.TimeoutExpired:
                    p.kill()
                    p.wait()
            if p.stdout is not None:
                p.stdout.close()
        self._router.close()  # the router last, by its own pid
        self.log.close()


async def _subscribed(bus: Bus, keys: Keys) -> None:
    """Wait until the bus reports the recorder's subscription, so the first messages are not lost to it."""
    deadline = time.monotonic() + 10.0
    while not bus.has_subscribers(keys.tick):
        assert time.monotonic() < deadline, "the recorder's subscription never reached the publisher"
        await asyncio.sleep(0.01)


async def publish(rig: Rig, per_tick_pause: float = 0.0, stop_after_s: float | None = None) -> Counter[str]:
    """Publish the synthetic run as fast as the bus takes it; returns messages sent per topic."""
    keys = Keys(rig.opts.run_id)
    sent: Counter[str] = Counter()
    started = time.monotonic()
    with Bus(client_config([rig.endpoint]), rig.opts.run_id) as bus:
        await _subscribed(bus, keys)
        for target, msg in synthetic_traffic(rig.opts):
            bus.put_bytes(key_of(keys, target, msg), encode(msg))
            sent[topic_of(msg)] += 1
            if type(msg).__name__ == "WorldFrame":
                await asyncio.sleep(per_tick_pause)
                if stop_after_s is not None and time.monotonic() - started > stop_after_s:
                    break
        await asyncio.sleep(0.2)
    return sent


@pytest.fixture
def rig_factory(tmp_path: Path):  # type: ignore[no-untyped-def]
    rigs: list[Rig] = []

    def make(opts: SynthOptions, endpoint: str | None = None) -> Rig:
        rig = Rig(tmp_path, opts, endpoint)
        rigs.append(rig)
        return rig

    yield make
    for r in rigs:
        r.stop()


async def test_the_recorder_keeps_up_with_a_full_speed_run_and_loses_nothing(rig_factory) -> None:  # type: ignore[no-untyped-def]
    opts = SynthOptions(
        run_id="rec-1-000001", ticks=1500, wanderers=5, retrievers=0, beacons=0, faults=FaultPlan(loss=0.2)
    )
    rig = rig_factory(opts)
    t0 = time.monotonic()
    sent = await publish(rig)
    assert rig.recorder.wait(20) == 0, "the recorder stops by itself after the run's RunEnd"
    elapsed = time.monotonic() - t0
    with TraceReader(str(rig.out)) as r:
        assert r.complete
        counts = r.channel_counts()
        assert counts is not None
        got = {t: n for t, n in counts.items() if n and t != "/world/scene"}
        assert got == dict(sent), "every message published is in the file"
        assert counts["/world/scene"] == sent["/world/frame"] == opts.ticks
        assert lost(r)["check"]["equal"]
        recorder = r.metadata("stats")
    assert recorder is not None
    stats = msgspec.json.decode(recorder["recorder"])
    assert stats["rejected"] == 0 and stats["write_failed"] == 0
    rate = sum(sent.values()) / elapsed
    print(
        f"\nrecorder: {sum(sent.values())} messages in {elapsed:.2f} s end to end = {rate:,.0f} messages/s, "
        f"{opts.ticks / elapsed:,.0f} ticks/s; recorder's own span {stats['span_s']} s"
    )


async def _until_whole(path: Path, ticks: int, timeout: float = 30.0) -> None:
    """Poll the file a live recorder writes until its reader finds that many whole ticks in it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with TraceReader(str(path)) as r:
                if (r.cut_at or 0) >= ticks:
                    return
        except TraceError:  # not yet a readable file: the writer has not flushed its first chunk
            pass
        await asyncio.sleep(0.05)
    raise AssertionError(f"{path.name}: fewer than {ticks} whole ticks after {timeout} s")


async def test_a_recorder_killed_by_sigkill_leaves_a_file_read_up_to_its_last_complete_chunk(rig_factory) -> None:  # type: ignore[no-untyped-def]
    opts = SynthOptions(run_id="rec-1-000002", ticks=100_000, wanderers=5, retrievers=0, beacons=0)
    rig = rig_factory(opts)
    task = asyncio.ensure_future(publish(rig, per_tick_pause=0.001, stop_after_s=6.0))
    await _until_whole(rig.out, 101)  # complete chunks are on disk: the kill cuts a file with something in it
    os.kill(rig.recorder.pid, signal.SIGKILL)
    assert rig.recorder.wait(5) == -signal.SIGKILL
    size_at_kill = rig.out.stat().st_size
    await task
    with TraceReader(str(rig.out)) as r:
        assert not r.complete and r.size == size_at_kill
        facts = info(r)
        assert facts["source"] == "scan" and facts["frames"] > 100
        assert facts["run"] == opts.run_id
        frames = [msgspec.json.decode(d)["tick"] for _t, _x, d in r.messages(["/world/frame"])]
    assert frames == list(range(1, len(frames) + 1)), "frames up to the cut, none missing"


async def _publish_paced(rig: Rig, until: float, per_tick_s: float) -> dict[int, float]:
    """The synthetic run at a steady tick rate until `until` (monotonic); when each tick's frame went out."""
    keys = Keys(rig.opts.run_id)
    sent_at: dict[int, float] = {}
    with Bus(client_config([rig.endpoint]), rig.opts.run_id) as bus:
        await _subscribed(bus, keys)
        next_at = time.monotonic()
        for target, msg in synthetic_traffic(rig.opts):
            bus.put_bytes(key_of(keys, target, msg), encode(msg))
            if type(msg).__name__ == "WorldFrame":
                sent_at[msg.tick] = time.monotonic()
                next_at += per_tick_s
                await asyncio.sleep(max(0.0, next_at - time.monotonic()))
                if time.monotonic() >= until:
                    break
    return sent_at


async def test_a_recorder_killed_at_20_random_moments_leaves_files_whole_to_within_half_a_second(rig_factory) -> None:  # type: ignore[no-untyped-def]
    import random

    draw = random.Random(24)
    losses: list[float] = []
    # One router carries the 20 runs (each its own run id); each recorder is started and killed anew.
    with _router() as (_proc, endpoint):
        for i in range(20):
            losses.append(await _kill_one(rig_factory, endpoint, i, draw.uniform(0.5, 1.5)))
    print(f"20 SIGKILLs: run lost before each kill, median {sorted(losses)[10]:.2f} s, worst {max(losses):.2f} s")
    # The flush interval and its timer, the ticks left to settle, and a recorder the machine let wait: with both
    # workers of `make test` busy, one kill in 20 found it once 0.18 s behind its timer.
    assert max(losses) <= FLUSH_S + TIMER_S + 3 / 100 + SCHEDULING_S, losses


async def _kill_one(rig_factory: Any, endpoint: str, i: int, kill_after: float) -> float:
    """Record one paced run, SIGKILL its recorder after kill_after s; how much of the run it lost (s)."""
    opts = SynthOptions(run_id=f"cut-{i}-00000{i % 10}", ticks=100_000, wanderers=5, retrievers=2, beacons=1)
    rig = rig_factory(opts, endpoint)
    started = time.monotonic()
    task = asyncio.ensure_future(_publish_paced(rig, started + kill_after + 0.5, 1 / 100))
    await asyncio.sleep(kill_after + 0.3)  # the publisher's own wait for the subscription, then the run
    os.kill(rig.recorder.pid, signal.SIGKILL)
    killed_at = time.monotonic()
    assert rig.recorder.wait(5) == -signal.SIGKILL
    sent_at = await task
    with TraceReader(str(rig.out)) as r:
        cut = r.cut_at
        assert cut is not None and cut >= 1, (i, cut)
        frames = [msgspec.json.decode(d)["tick"] for _t, _x, d in r.messages(["/world/frame"])]
        acts = {msgspec.json.decode(d)["tick"] for _t, _x, d in r.messages(["/act/act"])}
    # Every tick up to the cut is whole: its frame and its acts are there, and nothing after it is read.
    assert frames == list(range(1, cut + 1)) and acts >= set(range(1, cut + 1)), i
    assert max(acts) <= cut
    rig.stop()
    return killed_at - sent_at[cut]
