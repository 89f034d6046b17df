"""The bus's hand-off from Zenoh's threads to the loop, and the loop's one-waiter wake-up."""

from __future__ import annotations

import asyncio
import threading
import time
from dataclasses import dataclass, field

from protocol.transport import Handoff, Waker


@dataclass
class _Payload:
    data: bytes

    def to_bytes(self) -> bytes:
        return self.data


@dataclass
class _Sample:
    key_expr: str
    payload: _Payload


@dataclass
class _BusSide:
    loop: asyncio.AbstractEventLoop
    handoff_overflow: int = 0
    got: list[tuple[str, bytes]] = field(default_factory=list)


def _handoff(limit: int = 100) -> tuple[_BusSide, Handoff, Waker]:
    side = _BusSide(asyncio.get_running_loop())
    waker = Waker()

    def target(key: str, data: bytes) -> None:
        side.got.append((key, data))
        waker.set()

    return side, Handoff(side, target, limit), waker  # type: ignore[arg-type]


def _from_zenoh_thread(handoff: Handoff, *payloads: bytes) -> None:
    """Call the callback from another thread, as Zenoh does, and return once it has run."""

    def run() -> None:
        for i, p in enumerate(payloads):
            handoff(_Sample(f"k/{i}", _Payload(p)))  # type: ignore[arg-type]

    t = threading.Thread(target=run)
    t.start()
    t.join()


async def test_a_sample_from_a_zenoh_thread_reaches_the_target_on_the_loop() -> None:
    side, handoff, waker = _handoff()
    _from_zenoh_thread(handoff, b"a", b"b")
    t0 = time.monotonic()
    await waker.wait(5.0)  # awaited directly: the waiter exists before the loop runs the drain
    assert time.monotonic() - t0 < 4.0
    # Both were pending when the one scheduled drain ran, so both arrived in that call.
    assert side.got == [("k/0", b"a"), ("k/1", b"b")]


async def test_below_its_wake_threshold_a_backlog_waits_for_a_flush() -> None:
    side, handoff, waker = _handoff()
    handoff.wake_at = 3
    _from_zenoh_thread(handoff, b"a", b"b")
    await waker.wait(0.05)  # nothing is scheduled, so only the timeout ends this wait
    assert side.got == []
    handoff.flush()
    assert side.got == [("k/0", b"a"), ("k/1", b"b")]


async def test_the_sample_that_reaches_the_threshold_wakes_the_loop() -> None:
    side, handoff, waker = _handoff()
    handoff.wake_at = 2
    _from_zenoh_thread(handoff, b"a")
    _from_zenoh_thread(handoff, b"b")
    t0 = time.monotonic()
    await waker.wait(5.0)
    assert time.monotonic() - t0 < 4.0
    assert [d for _, d in side.got] == [b"a", b"b"]


async def test_a_full_backlog_refuses_and_counts_instead_of_growing() -> None:
    side, handoff, _ = _handoff(limit=2)
    handoff.wake_at = 10
    _from_zenoh_thread(handoff, b"a", b"b", b"c", b"d")
    handoff.flush()
    assert [d for _, d in side.got] == [b"a", b"b"]
    assert side.handoff_overflow == 2


async def test_a_waker_returns_at_its_timeout_when_nobody_sets_it() -> None:
    waker = Waker()
    t0 = time.monotonic()
    await waker.wait(0.05)
    assert time.monotonic() - t0 >= 0.04
    waker.set()  # nobody waits: forgotten, and harmless


async def test_expect_takes_what_came_and_lets_only_the_last_awaited_sample_wake_the_loop() -> None:
    side, handoff, waker = _handoff()
    handoff.wake_at = 5
    _from_zenoh_thread(handoff, b"a", b"b")
    assert handoff.expect(lambda: 4 - len(side.got)) == 2
    assert handoff.wake_at == 2
    _from_zenoh_thread(handoff, b"c")
    await waker.wait(0.05)  # one of the two still to come: no drain, so only the timeout ends this
    assert len(side.got) == 2
    _from_zenoh_thread(handoff, b"d")
    t0 = time.monotonic()
    await waker.wait(5.0)
    assert time.monotonic() - t0 < 4.0
    assert [d for _, d in side.got] == [b"a", b"b", b"c", b"d"]


async def test_expect_does_not_lose_the_last_sample_arriving_before_the_threshold_is_lowered() -> None:
    side, handoff, _ = _handoff()
    handoff.wake_at = 3
    late = [b"c"]

    def remaining() -> int:
        # The last awaited sample comes in now, while wake_at is still 3: it schedules no drain.
        if late:
            handoff(_Sample("k/late", _Payload(late.pop())))  # type: ignore[arg-type]
        return 3 - len(side.got)

    _from_zenoh_thread(handoff, b"a", b"b")
    assert handoff.expect(remaining) == 0
    assert [d for _, d in side.got] == [b"a", b"b", b"c"]
