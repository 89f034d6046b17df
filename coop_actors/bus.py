"""The shell around one Zenoh session: typed, counted, loop-safe pub/sub and presence.

Zenoh callbacks run on Zenoh's own threads; here they only hand raw bytes to the
asyncio loop with ``call_soon_threadsafe``. Decoding, validation and counting happen
on the loop, so a bad payload can never raise inside a Zenoh thread.
"""

from __future__ import annotations

import asyncio
import json
import socket
from collections import deque
from collections.abc import Callable
from contextlib import AbstractContextManager, suppress
from pathlib import Path
from typing import Any, Generic, TypeVar

import structlog
import zenoh

from protocol.codec import TopicCodec, encode
from protocol.errors import BusError, DecodeError

__all__ = ["Bus", "Handoff", "Inbox", "RejectCounter", "Waker", "client_config", "free_port", "router_config"]

T = TypeVar("T")
log = structlog.get_logger("coop.bus")

LEASE_MS = 1000  # a hung creature is noticed within about a second
HANDOFF_LIMIT = 100_000  # samples a subscription may hold for the loop before it refuses and counts them


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port on host that was free a moment ago (the router retries if it is taken)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _base_config(config_file: str | None) -> zenoh.Config:
    if config_file:
        if not Path(config_file).is_file():
            raise BusError(f"zenoh config file {config_file!r} does not exist")
        return zenoh.Config.from_file(config_file)
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    # Without this a router spends 500 ms scouting at open, a third of the start-up budget.
    conf.insert_json5("scouting/delay", "0")
    # Shared memory would map ~18 MB into every process for payloads of a few hundred bytes.
    conf.insert_json5("transport/shared_memory/enabled", "false")
    return conf


def client_config(
    connect: list[str], config_file: str | None = None, lease_ms: int = LEASE_MS, peer: bool = False
) -> zenoh.Config:
    """A client session connecting to the given endpoints, multicast scouting off.

    With peer, a peer session instead: it listens on a port of its own, learns the other
    peers from the router's gossip and sends to them directly, one hop instead of two.
    A config file supplies everything else (TLS, authentication, timeouts); its own
    mode and connect endpoints win when it sets them.
    """
    conf = _base_config(config_file)
    if peer and not config_file:
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        conf.insert_json5("scouting/gossip/enabled", "true")
    if not config_file or _unset(conf, "mode"):
        conf.insert_json5("mode", '"peer"' if peer else '"client"')
    if not config_file or _unset(conf, "connect/endpoints"):
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    if not config_file:
        conf.insert_json5("transport/link/tx/lease", str(lease_ms))
    return conf


def router_config(listen: list[str], config_file: str | None = None, gossip: bool = False) -> zenoh.Config:
    """A router session listening on the given endpoints (gossiping peers to each other with gossip)."""
    conf = _base_config(config_file)
    if gossip:
        conf.insert_json5("scouting/gossip/enabled", "true")
    conf.insert_json5("mode", '"router"')
    if not config_file or _unset(conf, "listen/endpoints"):
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if not config_file:
        conf.insert_json5("connect/endpoints", "[]")
    return conf


def _unset(conf: zenoh.Config, key: str) -> bool:
    try:
        value = json.loads(conf.get_json(key))
    except (zenoh.ZError, ValueError):
        return True
    return value in (None, [], {}, "")


class Waker:
    """One waiter at a time on the loop, woken by set(); no task per wait, since the tick loop waits per message.

    A set() with nobody waiting is forgotten: callers re-check their condition before each wait,
    and both run on the loop, so no wake-up can fall between the check and the wait.
    """

    def __init__(self) -> None:
        self._waiter: asyncio.Future[None] | None = None

    def set(self) -> None:
        w = self._waiter
        if w is not None and not w.done():
            w.set_result(None)

    async def wait(self, timeout: float) -> None:
        """Return when set() is called or timeout seconds pass, whichever is first."""
        loop = asyncio.get_running_loop()
        self._waiter = w = loop.create_future()
        handle = loop.call_later(max(0.0, timeout), self.set)
        try:
            await w
        finally:
            handle.cancel()
            self._waiter = None


class RejectCounter:
    """Counts rejected payloads by topic and reason, and logs each with a structured event."""

    def __init__(self) -> None:
        self.total = 0
        self.by_reason: dict[str, int] = {}

    def reject(self, topic: str, key: str, exc: DecodeError, size: int) -> None:
        self.total += 1
        tag = f"{topic}:{exc.reason}"
        self.by_reason[tag] = self.by_reason.get(tag, 0) + 1
        log.warning("message_rejected", topic=topic, key=key, reason=exc.reason, error=str(exc), size=size)


class Inbox(Generic[T]):
    """One subscription's gate on the loop: decode and validate, then hand to the handler; rejects are counted."""

    def __init__(
        self,
        codec: TopicCodec[T],
        run_id: str,
        rejects: RejectCounter,
        handler: Callable[[str, T], None],
        sender_from_key: Callable[[str], str] | None,
    ) -> None:
        self.codec = codec
        self.run_id = run_id
        self.rejects = rejects
        self.handler = handler
        self._sender_from_key = sender_from_key

    def offer(self, key: str, data: bytes) -> None:
        """Runs on the loop: a bad payload is logged and counted here and goes no further."""
        sender = self._sender_from_key(key) if self._sender_from_key else None
        try:
            msg = self.codec.decode(data, self.run_id, sender)
        except DecodeError as exc:
            self.rejects.reject(self.codec.topic, key, exc, len(data))
            return
        self.handler(key, msg)


class Handoff:
    """A Zenoh callback that hands samples to a target on the loop, one loop wake-up per burst.

    On Zenoh's thread it only copies the bytes out and, when ``len(pending) >= wake_at``,
    schedules a drain with ``call_soon_threadsafe``. The loop can raise ``wake_at`` while it
    does not need the samples yet (a creature holding no tick, a world waiting for N acts),
    ``flush()`` them itself, and lower ``wake_at`` again through ``expect``, which makes sure
    no sample that came in meanwhile is left without a drain.
    """

    def __init__(self, bus: Bus, target: Callable[[str, bytes], None], limit: int) -> None:
        self._bus = bus
        self._loop = bus.loop
        self._target = target
        self._limit = limit
        self._pending: deque[tuple[str, bytes]] = deque()
        self._scheduled = False  # read and written only under the GIL
        self.wake_at = 1

    def flush(self) -> None:
        """On the loop: hand every pending sample to the target now."""
        self._scheduled = False
        pending = self._pending
        while pending:
            key, data = pending.popleft()
            self._target(key, data)

    def expect(self, remaining: Callable[[], int]) -> int:
        """On the loop: flush, then wake the loop only with the last of `remaining()` samples still to come.

        Returns that count (0: nothing more awaited; any sample then wakes the loop). A sample that
        came in after the flush but before ``wake_at`` was lowered would not schedule a drain, so
        the two are repeated until no sample is pending once ``wake_at`` is set: from then on, the
        sample that completes the count finds ``len(pending) >= wake_at`` and schedules one.
        """
        while True:
            self.flush()
            left = remaining()
            self.wake_at = max(1, left)
            if not self._pending:
                return left

    def __call__(self, sample: zenoh.Sample) -> None:
        # Zenoh thread: copy out the bytes and hand off; never block, never call Zenoh.
        pending = self._pending
        if len(pending) >= self._limit:
            self._bus.handoff_overflow += 1
            return
        pending.append((str(sample.key_expr), sample.payload.to_bytes()))
        if self._scheduled or len(pending) < self.wake_at:
            return  # a drain is already queued, or the loop will flush when it wants these
        self._scheduled = True
        try:  # noqa: SIM105  (a with-block costs more on this per-sample path)
            self._loop.call_soon_threadsafe(self.flush)
        except RuntimeError:
            pass  # the loop has closed during shutdown; nothing is waiting for this sample


class Bus(AbstractContextManager["Bus"]):
    """One Zenoh session with the project's conventions: BLOCK puts, loop hand-off, tokens kept."""

    def __init__(self, conf: zenoh.Config, run_id: str, loop: asyncio.AbstractEventLoop | None = None) -> None:
        self.run_id = run_id
        self.loop = loop or asyncio.get_running_loop()
        self.rejects = RejectCounter()
        self._conf = conf
        self._session: zenoh.Session | None = None
        self._entities: list[Any] = []  # kept: an entity that is garbage-collected is undeclared
        self._publishers: dict[tuple[str, bool], zenoh.Publisher] = {}
        self.closed = False
        self.handoff_overflow = 0  # samples refused because a subscription's backlog was full

    def __enter__(self) -> Bus:
        try:
            self._session = zenoh.open(self._conf)
        except zenoh.ZError as exc:
            raise BusError(f"cannot open zenoh session: {exc}") from None
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self.closed:
            return
        self.closed = True
        for ent in reversed(self._entities):
            with suppress(zenoh.ZError):
                ent.undeclare()
        self._entities.clear()
        for pub in self._publishers.values():
            with suppress(zenoh.ZError):
                pub.undeclare()  # type: ignore[no-untyped-call]
        self._publishers.clear()
        if self._session is not None:
            self._session.close()  # type: ignore[no-untyped-call]

    @property
    def session(self) -> zenoh.Session:
        if self._session is None or self.closed:
            raise BusError("bus is not open")
        return self._session

    def subscribe(
        self,
        key: str,
        codec: TopicCodec[T],
        handler: Callable[[str, T], None],
        sender_from_key: Callable[[str], str] | None = None,
    ) -> Handoff:
        """Subscribe key; each valid message is handed to handler on the loop, in arrival order.

        The returned Handoff lets a caller that knows how many samples it waits for wake the
        loop only when they may all be there (``wake_at``), and take what came meanwhile (``flush``).
        """
        inbox: Inbox[T] = Inbox(codec, self.run_id, self.rejects, handler, sender_from_key)
        handoff = Handoff(self, inbox.offer, HANDOFF_LIMIT)
        self._entities.append(self.session.declare_subscriber(key, handoff))
        return handoff

    def subscribe_raw(self, key: str, handler: Callable[[str, bytes], None]) -> Handoff:
        """Subscribe key with a raw-bytes handler that runs on the loop (its Handoff as in `subscribe`)."""
        handoff = Handoff(self, handler, HANDOFF_LIMIT)
        self._entities.append(self.session.declare_subscriber(key, handoff))
        return handoff

    def put(self, key: str, msg: Any, express: bool = True) -> int:
        """Publish msg on key with congestion control BLOCK (never silently dropped); returns bytes sent.

        ``express=False`` lets Zenoh batch the message with others on the same link (a router
        forwarding many senders' RF to one receiver sends them in one frame, and the receiver spends
        about a third as much CPU per message). Use it only for messages nobody waits on at once; order
        within one sender and priority is kept either way.
        """
        data = encode(msg)
        self.put_bytes(key, data, express)
        return len(data)

    def _publisher(self, key: str, express: bool = True) -> zenoh.Publisher:
        pub = self._publishers.get((key, express))
        if pub is None:
            pub = self.session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK, express=express)
            self._publishers[(key, express)] = pub
        return pub

    def put_bytes(self, key: str, data: bytes, express: bool = True) -> None:
        self._publisher(key, express).put(data)

    def has_subscribers(self, key: str) -> bool:
        """Whether anyone listens on key now (a put nobody hears still costs the caller)."""
        status: Any = self._publisher(key).matching_status  # the stubs say bool; it is a MatchingStatus
        return bool(status.matching)

    def declare_token(self, key: str) -> None:
        """Announce presence on key until the session closes (or the process dies)."""
        self._entities.append(self.session.liveliness().declare_token(key))

    def watch_liveliness(self, pattern: str, on_change: Callable[[str, bool], None]) -> None:
        """Call on_change(key, alive) on the loop whenever a token matching pattern appears or goes."""

        def deliver(key: str, kind: bytes) -> None:
            on_change(key, kind == b"+")

        loop = self.loop

        def callback(sample: zenoh.Sample) -> None:
            alive = b"+" if sample.kind == zenoh.SampleKind.PUT else b"-"
            with suppress(RuntimeError):
                loop.call_soon_threadsafe(deliver, str(sample.key_expr), alive)

        self._entities.append(self.session.liveliness().declare_subscriber(pattern, callback, history=True))

    def declare_queryable(self, key: str, handler: Callable[[zenoh.Query], None]) -> None:
        """A queryable whose queries are handed to handler on the loop (the handler replies and drops)."""
        loop = self.loop

        def callback(query: zenoh.Query) -> None:
            try:
                loop.call_soon_threadsafe(handler, query)
            except RuntimeError:
                query.drop()  # type: ignore[no-untyped-call]

        self._entities.append(self.session.declare_queryable(key, callback))
