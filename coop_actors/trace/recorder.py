"""The recorder process: one Zenoh client session subscribed to the whole run, writing every message to MCAP.

It observes and never acts, so it alone besides the world hears every creature's observation
(``world/obs/<name>``), and records each on the trace's ``/world/obs`` channel.
"""

from __future__ import annotations

import asyncio
import signal
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec
import structlog

from coop_actors.trace.channels import decode_key
from coop_actors.trace.foxglove import SceneBuilder
from coop_actors.trace.writer import TraceWriter
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import RunEnd, WorldFrame
from protocol.transport import Bus, client_config

__all__ = ["TIMER_S", "RecorderOptions", "run_recorder"]

log = structlog.get_logger("coop.recorder")

QUIET_S = 0.3  # after RunEnd: stop once the bus has been quiet this long (the creatures' byes come in first)
DRAIN_MAX_S = 2.5  # but never wait longer than this, which stays inside the launcher's stop grace
TIMER_S = 0.1  # how often the recorder checks for groups due to flush (and for the run's end)


@dataclass(frozen=True, slots=True)
class RecorderOptions:
    """How the recorder is started."""

    run_id: str
    seed: int
    scenario_path: str
    out: str
    connect: list[str]
    config_file: str | None = None
    scenes: bool = True
    peer: bool = False  # a peer session (the peer bus profile) instead of a client of the router
    realtime_hz: float = 0.0  # the run's wall-clock rate, for its readers (0: lockstep)


class _Recorder:
    def __init__(self, opts: RecorderOptions, writer: TraceWriter, bus: Bus) -> None:
        self.opts = opts
        self.keys = Keys(opts.run_id)
        self.writer = writer
        self.bus = bus
        self.received = 0
        self.ignored = 0
        self.failed = 0
        self.ended_at: float | None = None
        self.last_at = time.monotonic()
        self.first_at: float | None = None
        self.live_faults = ""  # the fault plan as an operator last changed it (JSON), for the trace tools

    def on_raw(self, key: str, data: bytes) -> None:
        """Runs on the loop: decode by key, write; a bad payload is counted and logged, never raised."""
        now = time.monotonic()
        self.last_at = now
        if self.first_at is None:
            self.first_at = now
        self.received += 1
        try:
            msg = decode_key(self.keys, key, data)
        except DecodeError as exc:
            self.bus.rejects.reject("trace", key, exc, len(data))
            return
        if msg is None:
            self.ignored += 1
            return
        try:
            self.writer.add(msg)
        except Exception as exc:  # a writer bug must not cost the rest of the trace
            self.failed += 1
            log.error("trace_write_failed", key=key, error=repr(exc))
            return
        if isinstance(msg, WorldFrame) and msg.faults is not None:
            self.live_faults = msgspec.json.encode(msg.faults).decode()
        if isinstance(msg, RunEnd) and key == self.keys.tick and self.ended_at is None:
            self.ended_at = now

    def summary(self) -> dict[str, Any]:
        span = (self.last_at - self.first_at) if self.first_at is not None else 0.0
        return {
            "received": self.received,
            "written": self.writer.stats.messages,
            "ignored": self.ignored,
            "rejected": self.bus.rejects.total,
            "rejected_by": dict(self.bus.rejects.by_reason),
            "write_failed": self.failed,
            "span_s": round(span, 4),
            "messages_per_s": round(self.received / span, 1) if span > 0 else None,
        }


def _scene_builder(scenario: Any) -> SceneBuilder:
    creatures = scenario.get("creatures", []) if isinstance(scenario, dict) else []
    kinds = {str(c.get("name")): str(c.get("kind", "")) for c in creatures}
    arms = {str(c.get("name")): float(c.get("arm_length", 0) or 0) for c in creatures}
    return SceneBuilder(kinds, arms)


async def run_recorder(opts: RecorderOptions) -> int:
    """Record the run until its RunEnd (plus a short drain) or SIGTERM/SIGINT; returns an exit code."""
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    try:
        text = Path(opts.scenario_path).read_text()
    except OSError as exc:
        log.error("scenario_unreadable", path=opts.scenario_path, error=str(exc))
        text = "{}"
    try:
        scenario = msgspec.json.decode(text)
    except msgspec.DecodeError:
        scenario = {}
    name = str(scenario.get("name", "")) if isinstance(scenario, dict) else ""
    Path(opts.out).parent.mkdir(parents=True, exist_ok=True)
    writer = TraceWriter(opts.out, scenes=_scene_builder(scenario) if opts.scenes else None)
    extra = {"realtime_hz": repr(opts.realtime_hz)} if opts.realtime_hz > 0 else {}
    writer.write_run(opts.run_id, opts.seed, name, text, **extra)
    rec: _Recorder | None = None
    try:
        with Bus(client_config(opts.connect, opts.config_file, peer=opts.peer), opts.run_id, loop) as bus:
            rec = _Recorder(opts, writer, bus)
            # Everything, the addressed copies of RF too (ignored: the broadcast copy is recorded). With one
            # subscription per channel instead, every trace once lost the world's first frame: the world asked
            # Zenoh's matching status, which lagged the subscription; a recorded run's world no longer asks.
            bus.subscribe_raw(rec.keys.everything, rec.on_raw)
            sys.stdout.write(f"ready {opts.out}\n")
            sys.stdout.flush()
            log.info("recorder_ready", run=opts.run_id, out=opts.out)
            stop_task = asyncio.ensure_future(stop.wait())
            try:
                while not stop.is_set():
                    await asyncio.wait({stop_task}, timeout=TIMER_S)
                    writer.flush_due()
                    if rec.ended_at is not None:
                        now = time.monotonic()
                        if now - rec.last_at >= QUIET_S or now - rec.ended_at >= DRAIN_MAX_S:
                            break
            finally:
                stop_task.cancel()
    finally:
        stats = rec.summary() if rec is not None else {}
        live = {"live_faults": rec.live_faults} if rec is not None and rec.live_faults else {}
        writer.finish(recorder=msgspec.json.encode(stats).decode(), **live)
        log.info(
            "recorder_stopped",
            run=opts.run_id,
            out=opts.out,
            ended=rec is not None and rec.ended_at is not None,
            **stats,
        )
    return 0
