"""A live run as the page sees it: what the bus carries, gathered on the loop, off the lockstep's path.

The view is one more subscriber, like the recorder: it declares no queryable and publishes nothing
the lockstep waits for. It listens to the trace keys, which nobody waits on (world frames, fault
decisions, verdicts), and to the observations only of the creatures a page has selected, for their
rings and vision; not to the acts or the RF, which the lockstep waits on: each key a subscriber
adds costs the router a copy of every message on it, on the lockstep's path. Counters are counted
from the decisions. Its Zenoh callbacks only copy bytes out, without waking the loop (`FLUSH_S`
batches them), and observations are decoded only when a scene is built.
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections import deque
from collections.abc import Callable
from dataclasses import replace
from typing import Any

import msgspec
import structlog

from coop_actors.operator import live_runs
from coop_actors.trace.channels import decode_key
from coop_actors.view.controls import Facts
from coop_actors.view.replay import TRAIL
from coop_actors.view.scene import (
    FADE,
    Flight,
    Member,
    Moment,
    Scan,
    Sensed,
    Status,
    build_scene,
    flight_of,
    fold_status,
    members_of,
    scans_of,
    sensed_of,
)
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import Counters, FaultDecisions, MsgId, Observation, Verdicts, WorldFrame
from protocol.scenario import Scenario
from protocol.transport import Bus

log = structlog.get_logger("coop.view")

__all__ = ["FLUSH_S", "LiveFeed", "asked_scenario", "find_run", "scenario_members"]

MAX_FLIGHTS = 20_000  # decisions kept for the lines; far more than FADE ticks of the busiest fleet
MAX_EVENTS = 50_000  # events kept for a page that connects late; older ones are left out
FLUSH_S = 0.04  # how often what the callbacks copied is handed to the feed: 25 loop wake-ups a second, not one a sample
Reject = Callable[[str, str, DecodeError, int], None]


async def find_run(run_id: str | None, exclude: set[str], stop: asyncio.Event, wait_s: float) -> dict[str, Any] | None:
    """The registration of run_id (or, without one, of a run not in exclude), waiting up to wait_s for it."""
    deadline = time.monotonic() + wait_s
    while not stop.is_set():
        runs = live_runs()
        if run_id is not None and run_id in runs:
            return runs[run_id]
        fresh = [info for rid, info in runs.items() if rid not in exclude]
        if run_id is None and fresh:
            return fresh[-1]  # the newest
        if time.monotonic() >= deadline:
            return None
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), 0.05)  # a polling interval: the registry is a folder of files
    return None


class LiveFeed:
    """Everything a live run's page needs, gathered from what the bus carries (on the loop; never blocks)."""

    def __init__(self, run_id: str, members: dict[str, Member], reject: Reject) -> None:
        self.keys = Keys(run_id)
        self.run = run_id
        self.members = members
        self.reject = reject
        self.frame: WorldFrame | None = None
        self.obs_raw: dict[str, bytes] = {}
        self.flights: deque[Flight] = deque(maxlen=MAX_FLIGHTS)
        self.scans: list[Scan] = []
        self.scanned: set[tuple[str, int]] = set()
        self.sensed: dict[str, Sensed] = {}
        self.following: set[str] = set()  # the creatures whose observations are subscribed to
        self.counts: dict[str, dict[str, int]] = {}  # receiver -> rf_delivered, rf_dropped, rf_duplicated
        self.sent_by: dict[str, tuple[int, int]] = {}  # sender -> (its newest incarnation, highest seq heard)
        self.status = Status()
        self.plans: dict[str, str] = {}
        self.trails: dict[str, deque[tuple[int, int]]] = {}
        self.tally: dict[str, int] = {}
        self.events: list[dict[str, Any]] = []
        self.events_dropped = 0  # events before events[0], left out to bound memory
        self.ended: str | None = None
        self.violations: list[dict[str, Any]] = []
        self.version = 0
        self.received = 0
        self._changed = asyncio.Event()
        self._scene: tuple[int, bytes] | None = None
        self._rates: deque[tuple[float, int]] = deque(maxlen=64)
        self.layout: dict[str, Any] | None = None  # the scenario's tick 0, drawn until the first scene comes

    # ------------------------------------------------------------------ what arrives (on the loop)

    def on_raw(self, key: str, data: bytes) -> None:
        self.received += 1
        rel = key[len(self.keys.root) + 1 :]
        if rel.startswith("world/obs/"):
            self.obs_raw[rel.rsplit("/", 1)[-1]] = data
            return
        try:
            msg = decode_key(self.keys, key, data)
        except DecodeError as exc:
            self.reject("view", key, exc, len(data))
            return
        if isinstance(msg, WorldFrame):
            self._frame(msg)
        elif isinstance(msg, FaultDecisions):
            for item in msg.items:
                self._decided(flight_of(msg.receiver, item), item.msg)
        elif isinstance(msg, Verdicts):
            self.end(msg.outcome, [{"checker": v.checker, "tick": v.tick, "detail": v.detail} for v in msg.failed])

    def _decided(self, f: Flight, mid: MsgId) -> None:
        """One injector decision: a line for the page, and the counts the creatures' own counters keep."""
        self.flights.append(f)
        self.tally[f.cause] = self.tally.get(f.cause, 0) + 1
        got = self.counts.setdefault(f.receiver, {})
        key = "rf_delivered" if f.due else "rf_dropped"
        got[key] = got.get(key, 0) + 1
        if len(f.due) > 1:
            got["rf_duplicated"] = got.get("rf_duplicated", 0) + 1
        # Each incarnation numbers its messages from 0: what it has sent is one more than the highest number heard.
        inc, top = self.sent_by.get(mid.sender, (mid.inc, -1))
        if mid.inc > inc:
            inc, top = mid.inc, -1
        if mid.inc == inc and mid.seq > top:
            self.sent_by[mid.sender] = (inc, mid.seq)

    def _frame(self, f: WorldFrame) -> None:
        self.frame = f
        self.plans.update(f.plans)
        self.status = fold_status(self.status, f.events)
        self.events.extend(msgspec.to_builtins(ev) for ev in f.events)
        if len(self.events) > MAX_EVENTS:
            cut = len(self.events) - MAX_EVENTS
            del self.events[:cut]
            self.events_dropped += cut
        for b in f.bodies:
            self.trails.setdefault(b.name, deque(maxlen=TRAIL)).append((b.x, b.y))
        while self.flights and f.tick - self.flights[0].last > 4 * FADE and len(self.flights) > 1000:
            self.flights.popleft()  # old decisions go, oldest first, once there are many
        self._rates.append((time.monotonic(), f.tick))
        self._bump()

    def end(self, outcome: str, violations: list[dict[str, Any]] | None = None) -> None:
        if self.ended is None:
            self.ended = outcome
            self.violations = violations or []
            self._bump()

    def _bump(self) -> None:
        self.version += 1
        self._changed.set()
        self._changed = asyncio.Event()

    async def wait_change(self, seen: int, timeout: float) -> None:
        """Return once the feed has moved past version `seen`, or after timeout."""
        if self.version != seen:
            return
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(self._changed.wait(), timeout)

    # ------------------------------------------------------------------ what the page gets

    def ticks_per_s(self) -> float | None:
        if len(self._rates) < 2:
            return None
        (t0, k0), (t1, k1) = self._rates[0], self._rates[-1]
        return round((k1 - k0) / (t1 - t0), 1) if t1 > t0 else None

    def _decode_latest(self) -> None:
        for name, data in self.obs_raw.items():
            try:
                o = decode_key(self.keys, f"{self.keys.root}/world/obs/{name}", data)
            except DecodeError as exc:
                self.reject("view", f"world/obs/{name}", exc, len(data))
                continue
            if isinstance(o, Observation):
                self.sensed[name] = sensed_of(o)
                if o.vision and (name, o.tick) not in self.scanned:
                    self.scanned.add((name, o.tick))
                    self.scans.extend(scans_of(o, name))
        self.obs_raw.clear()

    def _counters(self) -> dict[str, Counters]:
        names = set(self.counts) | set(self.sent_by)
        return {
            n: Counters(rf_sent=self.sent_by.get(n, (0, -1))[1] + 1, **self.counts.get(n, {})) for n in sorted(names)
        }

    def moment(self) -> Moment | None:
        if self.frame is None:
            return None
        self._decode_latest()
        t = self.frame.tick
        self.scans = [s for s in self.scans if t - s.tick <= FADE]
        self.scanned = {k for k in self.scanned if t - k[1] <= FADE}
        # An observation of tick t+1 already describes frame t's world; one ahead of the frame is shown with it.
        scans = [s if s.tick <= t else replace(s, tick=t) for s in self.scans]
        return Moment(
            frame=self.frame,
            sensed={n: s for n, s in self.sensed.items() if n in self.following},  # no stale rings
            scans=scans,
            flights=list(self.flights),
            status=self.status,
            plans=dict(self.plans),
            counters=self._counters(),
            trails={k: list(v) for k, v in self.trails.items()},
            tally=dict(self.tally),
        )

    def scene_bytes(self) -> tuple[int, bytes] | None:
        """The page's scene document of the current version (built once per version, shared by every page)."""
        if self._scene is not None and self._scene[0] == self.version:
            return self._scene
        m = self.moment()
        if m is None:
            return None
        doc = build_scene(m, self.members)
        doc.update(type="scene", run=self.run, ended=self.ended, tps=self.ticks_per_s(), violations=self.violations)
        self._scene = (self.version, msgspec.json.encode(doc))
        return self._scene

    def events_since(self, cursor: int) -> tuple[list[dict[str, Any]], int]:
        """Events from number `cursor` on (counted from the run's first), and the next cursor."""
        start = max(0, cursor - self.events_dropped)
        return self.events[start:], self.events_dropped + len(self.events)

    def facts(self) -> Facts | None:
        """What controls are checked against (None before the first frame)."""
        if self.frame is None:
            return None
        f = self.frame
        extent = {"block": 2.0**0.5}
        return Facts(
            run=self.run,
            tick=f.tick,
            radius=float(f.radius),
            creatures={b.name: b.alive and b.name not in self.status.gone for b in f.bodies},
            objects={o.name: o.size * extent.get(o.shape, 1.0) for o in f.objects},
            ended=self.ended,
        )


def scenario_members(path: str | None) -> dict[str, Member]:
    """Kinds, arms and ring ranges of a scenario given by name or file (empty without one)."""
    if not path:
        return {}
    from coop_actors.scenarios import resolve_scenario

    return members_of(msgspec.to_builtins(resolve_scenario(path)))


def asked_scenario(bus: Bus, run_id: str, timeout_s: float) -> Scenario | None:
    """The resolved scenario the run's world answers with on ctl/run, or None (blocks: run it in a thread)."""
    from protocol.runinfo import RunInfo

    for payload in bus.ask(Keys(run_id).run_info, timeout_s):
        try:
            return msgspec.msgpack.decode(payload, type=RunInfo).scenario
        except msgspec.DecodeError as exc:
            bus.rejects.reject("run_info", Keys(run_id).run_info, DecodeError("malformed", str(exc)), len(payload))
            log.warning("view_run_info_rejected", run=run_id, error=str(exc))  # the page draws from the first frame
    return None
