"""What a page can be looking at: a live run, a recorded one, or nothing yet; and how each takes a control."""

from __future__ import annotations

import asyncio
import contextlib
import os
from dataclasses import dataclass, field
from typing import Any, Protocol

import msgspec
import structlog

from coop_actors.view.controls import REPLAY_UNSUPPORTED, Control, ControlError, order_of
from coop_actors.view.live import LiveFeed
from coop_actors.view.replay import Replay
from protocol.errors import CoopError
from protocol.transport import Bus, Handoff
from protocol.transport.droppable import DroppableSubscription

__all__ = ["ControlStats", "LiveSource", "ReplaySource", "Source", "Waiting"]

log = structlog.get_logger("coop.view")

NEVER_WAKES = 1 << 30  # a Handoff's wake_at that no backlog reaches: the view's flusher takes the samples
PROC_WAIT_S = 15.0  # the launcher confirms a kill in milliseconds; this is for a gone (or starved) launcher
CMD_WAIT_S = 15.0  # likewise the world's answer to a command, on a machine busy with more than this run


@dataclass(slots=True)
class ControlStats:
    """What became of the page's controls: sent, refused by the view (by reason), refused by the world."""

    sent: int = 0
    rejected: int = 0
    rejected_by: dict[str, int] = field(default_factory=dict)
    refused_by_world: int = 0
    failed: int = 0

    def reject(self, reason: str) -> None:
        self.rejected += 1
        self.rejected_by[reason] = self.rejected_by.get(reason, 0) + 1


class Source(Protocol):
    """What the server asks of whatever the page looks at."""

    mode: str

    @property
    def version(self) -> int: ...

    def hello(self) -> dict[str, Any]: ...

    async def wait_change(self, seen: int, timeout: float) -> None: ...

    def scene_bytes(self) -> tuple[int, bytes] | None: ...

    def events_since(self, cursor: int) -> tuple[list[dict[str, Any]], int]: ...

    async def control(self, ctl: Control) -> str: ...

    def seek(self, tick: int) -> bytes: ...

    def follow(self, page: int, creature: str | None) -> None: ...


class _Still:
    """A source whose scene never changes on its own."""

    version = 0

    async def wait_change(self, seen: int, timeout: float) -> None:
        await asyncio.sleep(timeout)  # nothing will change: the pusher only needs to look again now and then

    def scene_bytes(self) -> tuple[int, bytes] | None:
        return None

    def events_since(self, cursor: int) -> tuple[list[dict[str, Any]], int]:
        return [], cursor

    def follow(self, page: int, creature: str | None) -> None:
        return None  # a replay has every creature's readings already; nothing to follow before a run


class Waiting(_Still):
    """No run yet: the page says what the view waits for."""

    mode = "waiting"

    def __init__(self, what: str) -> None:
        self.what = what

    def hello(self) -> dict[str, Any]:
        return {"mode": self.mode, "waiting_for": self.what, "unsupported": REPLAY_UNSUPPORTED}

    async def control(self, ctl: Control) -> str:
        raise ControlError("no_run", f"no run to send it to: the view is {self.what}")

    def seek(self, tick: int) -> bytes:
        raise ControlError("no_run", f"nothing to seek in: the view is {self.what}")


class ReplaySource(_Still):
    """A recorded run: scenes by tick on the page's request; nothing can be sent to it."""

    mode = "replay"

    def __init__(self, replay: Replay) -> None:
        self.replay = replay

    def hello(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "run": self.replay.run,
            "unsupported": REPLAY_UNSUPPORTED,
            "replay": self.replay.hello(),
        }

    async def control(self, ctl: Control) -> str:
        op = str(ctl.__struct_config__.tag)
        raise ControlError("replay", f"{op}: {REPLAY_UNSUPPORTED[op]}")

    def seek(self, tick: int) -> bytes:
        doc = self.replay.scene(tick)
        doc.update(type="scene", run=self.replay.run, ended=self.replay.outcome or "recorded", tps=None)
        return msgspec.json.encode(doc)


class LiveSource:
    """A live run: its feed, the bus it listens on, and where operator commands go."""

    mode = "live"

    def __init__(
        self, feed: LiveFeed, bus: Bus, endpoint: str, launcher_pid: int, stats: ControlStats, config: str | None = None
    ) -> None:
        self.handoffs: list[Handoff] = []  # the fixed subscriptions' (trace, process control)
        self.following: dict[int, str] = {}  # page -> the creature it has selected
        self.observed: dict[str, DroppableSubscription] = {}
        self.feed = feed
        self.config = config  # a secure run's operator config
        self.bus = bus
        self.endpoint = endpoint
        self.launcher_pid = launcher_pid
        self.stats = stats
        self.seq = os.getpid() * 97  # where this view's command numbers start: apart from other operators'
        self.log = log.bind(run=feed.run)

    @property
    def version(self) -> int:
        return self.feed.version

    def hello(self) -> dict[str, Any]:
        return {
            "mode": self.mode,
            "run": self.feed.run,
            "unsupported": {},
            "ended": self.feed.ended,
            "layout": self.feed.layout,
        }

    async def wait_change(self, seen: int, timeout: float) -> None:
        await self.feed.wait_change(seen, timeout)

    def scene_bytes(self) -> tuple[int, bytes] | None:
        return self.feed.scene_bytes()

    def events_since(self, cursor: int) -> tuple[list[dict[str, Any]], int]:
        return self.feed.events_since(cursor)

    def seek(self, tick: int) -> bytes:
        raise ControlError("live", "a live run cannot be scrubbed; replay its trace with coop view TRACE.mcap")

    def follow(self, page: int, creature: str | None) -> None:
        """Observe the creatures some page has selected, and no other: each costs the router a copy a tick."""
        facts = self.feed.facts()
        if creature is not None and (facts is None or creature in facts.creatures):
            self.following[page] = creature
        else:
            self.following.pop(page, None)
        wanted = set(self.following.values())
        if self.bus.closed:  # the run has ended and its bus is gone: a page closed now subscribes to nothing
            return
        for name in [n for n in self.observed if n not in wanted]:
            self.observed.pop(name).drop()
        for name in sorted(wanted - set(self.observed)):
            sub = DroppableSubscription(self.bus, self.feed.keys.obs(name), self.feed.on_raw, wake_at=NEVER_WAKES)
            self.observed[name] = sub
        self.feed.following = wanted

    def flush(self) -> None:
        """Hand what the callbacks copied to the feed (the loop is never woken by a sample)."""
        for h in self.handoffs:
            h.flush()
        for sub in self.observed.values():
            sub.handoff.flush()

    def close(self) -> None:
        for sub in self.observed.values():
            sub.drop()
        self.observed.clear()

    def launcher_alive(self) -> bool:
        try:
            os.kill(self.launcher_pid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True

    async def control(self, ctl: Control) -> str:
        """Check a control against the run and send it; the text for the page, or ControlError/CoopError."""
        facts = self.feed.facts()
        if facts is None:
            raise ControlError("no_frame", f"run {self.feed.run} has not ticked yet: wait for its first frame")
        self.seq += 1
        order = order_of(ctl, facts, self.seq)
        self.stats.sent += 1
        self.log.info("view_control_sent", tick=facts.tick, order=order.text)
        from coop_actors.operator import send_command

        run, cmd, config = self.feed.run, order.command, self.config
        reply = await asyncio.to_thread(
            lambda: send_command(run, self.endpoint, cmd, timeout_s=CMD_WAIT_S, config_file=config)
        )
        if not reply.ok:
            self.stats.refused_by_world += 1
            self.log.warning("view_control_refused", tick=facts.tick, order=order.text, error=reply.error)
            raise CoopError(f"the world refused {order.text}: {reply.error}")
        return f"{order.text}: applies at tick {reply.tick}"

    async def watch(self, stop: asyncio.Event) -> None:
        """Return when the run has ended (its verdicts came, or its launcher is gone) or stop is set."""
        while self.feed.ended is None and not stop.is_set():
            if not self.launcher_alive():
                self.feed.end("stopped")  # no verdicts came: the launcher went first
                break
            with contextlib.suppress(TimeoutError):
                await asyncio.wait_for(stop.wait(), 0.25)  # a polling interval for the launcher's pid
