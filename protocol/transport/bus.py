"""The shell around one Zenoh session: typed, counted, loop-safe pub/sub and presence."""

from __future__ import annotations

import asyncio
from collections.abc import Callable
from contextlib import AbstractContextManager, suppress
from typing import Any, TypeVar

import zenoh

from protocol.codec import TopicCodec, encode
from protocol.errors import BusError
from protocol.transport.handoff import HANDOFF_LIMIT, Handoff, Inbox, RejectCounter

__all__ = ["Bus"]

T = TypeVar("T")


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

    def ask(self, key: str, timeout_s: float) -> list[bytes]:
        """The payloads of every answer to one query on key (blocks: call it off the loop, e.g. in a thread)."""
        try:
            return [r.ok.payload.to_bytes() for r in self.session.get(key, timeout=timeout_s) if r.ok is not None]
        except zenoh.ZError as exc:
            raise BusError(f"query on {key} failed: {exc}") from None
