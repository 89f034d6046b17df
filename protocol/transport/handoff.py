"""Zenoh's callback threads to the asyncio loop: the hand-off, the decode gate and the reject counter.

Zenoh callbacks run on Zenoh's own threads; here they only copy the bytes out and hand them
to the loop with ``call_soon_threadsafe``. Decoding, validation and counting happen on the
loop, so a bad payload can never raise inside a Zenoh thread.
"""

from __future__ import annotations

import asyncio
from collections import deque
from collections.abc import Callable
from typing import Generic, Protocol, TypeVar

import structlog
import zenoh

from protocol.codec import TopicCodec
from protocol.errors import DecodeError

__all__ = ["HANDOFF_LIMIT", "Handoff", "Inbox", "RejectCounter"]

T = TypeVar("T")
log = structlog.get_logger("coop.bus")

HANDOFF_LIMIT = 100_000  # samples a subscription may hold for the loop before it refuses and counts them


class _Owner(Protocol):
    """What a Handoff needs of its bus: the loop, and where to count refused samples."""

    loop: asyncio.AbstractEventLoop
    handoff_overflow: int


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

    def __init__(self, bus: _Owner, target: Callable[[str, bytes], None], limit: int) -> None:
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
