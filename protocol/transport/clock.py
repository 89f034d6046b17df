"""Time as the shells see it: a Clock to read and wait on, and a one-waiter Waker.

The lockstep's waits (a tick's deadline, a resend, an RF wait) go through a Clock, so tests
drive them with ``FakeClock`` instead of sleeping (trio's MockClock idea).
"""

from __future__ import annotations

import asyncio
import time
from typing import Protocol

__all__ = ["Clock", "MonotonicClock", "Waker"]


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


class Clock(Protocol):
    """What a shell needs of time: read it, and wait on a Waker for at most a while."""

    def now(self) -> float: ...

    async def wait(self, waker: Waker, timeout: float) -> None:
        """Return when waker is set or timeout seconds (of this clock) have passed."""
        ...


class MonotonicClock:
    """The machine's monotonic clock (one clock for every process on a host)."""

    def now(self) -> float:
        return time.monotonic()

    async def wait(self, waker: Waker, timeout: float) -> None:
        await waker.wait(timeout)
