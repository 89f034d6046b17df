"""The floor under a fleet's tick rate: the same lockstep with no work in it, run beside the fleet.

A driver publishes a tick and waits for every creature process's answer; each answers at
once and does nothing else. Two hand-offs are measured:

- ``loop``: the project's own. Zenoh's callback thread hands the sample to the asyncio loop
  (``Bus.subscribe_raw``, a ``Handoff``), a task woken by a ``Waker`` publishes the answer.
  Every creature and the world do this, so no fleet can tick faster than this floor.
- ``thread``: the answer is published from Zenoh's callback thread. The Zenoh edge convention
  forbids it (a callback never calls Zenoh); it shows what the hand-off costs.

Two more choices are measured side by side with ``floor_run(..., transport=, loop_impl=)``: the
router's transport (``tcp`` on loopback, as fleets use, or ``unixsock``: Zenoh's unix-socket stream)
and the event loop of the answering processes and the driver (``asyncio``, or ``uvloop``, which the
creature, world and recorder processes use).

Run as ``python benchmarks/floor.py ENDPOINT NAME MODE PREFIX [LOOP]`` for one answering process.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import statistics
import sys
import tempfile
import threading
import time
from collections.abc import AsyncIterator
from typing import Any, Literal

import zenoh

from coop_actors.router import READY, router_argv, start_router
from coop_actors.router import READY_S as ROUTER_READY_S
from coop_actors.spawners import ChildProcess, open_spawner
from protocol.transport import Bus, Waker, client_config

__all__ = ["FloorMode", "LoopImpl", "Transport", "bench_router", "floor_run", "stop_processes"]

FloorMode = Literal["loop", "thread"]
Transport = Literal["tcp", "unixsock"]
LoopImpl = Literal["asyncio", "uvloop"]
TICK_BYTES = 64
ANSWER_BYTES = 44
READY_S = 60.0  # 50 processes importing zenoh on two busy cores take a while
ANSWER_WAIT_S = 2.0


def _answer(tick: bytes, name: bytes) -> bytes:
    return (tick[:4] + name).ljust(ANSWER_BYTES, b".")


def _thread_creature(endpoint: str, name: str, prefix: str) -> None:
    stop, ticked = threading.Event(), threading.Event()
    me = name.encode()
    with zenoh.open(client_config([endpoint])) as s:
        pub = s.declare_publisher(
            f"{prefix}/ans/{name}", congestion_control=zenoh.CongestionControl.BLOCK, express=True
        )

        def on_tick(sample: zenoh.Sample) -> None:
            data = sample.payload.to_bytes()
            if data == b"stop":
                stop.set()
            else:
                ticked.set()
                pub.put(_answer(data, me))

        sub = s.declare_subscriber(f"{prefix}/tick", on_tick)
        while not ticked.wait(0.05):
            pub.put(b"hello")  # until the driver's first tick; then answers say we are here
        stop.wait()
        sub.undeclare()  # type: ignore[no-untyped-call]


async def _loop_creature(endpoint: str, name: str, prefix: str) -> None:
    loop = asyncio.get_running_loop()
    me = name.encode()
    key = f"{prefix}/ans/{name}"
    with Bus(client_config([endpoint]), prefix, loop) as bus:
        ticks: list[bytes] = []
        waker = Waker()

        def on_tick(_key: str, data: bytes) -> None:
            ticks.append(data)
            waker.set()

        bus.subscribe_raw(f"{prefix}/tick", on_tick)
        started = False
        while True:
            if not ticks:
                if not started:
                    bus.put_bytes(key, b"hello")
                await waker.wait(0.05)
                continue
            started = True
            data = ticks.pop(0)
            if data == b"stop":
                return
            bus.put_bytes(key, _answer(data, me))


async def _drive(endpoint: str, prefix: str, names: list[str], ticks: int, warmup: int) -> dict[str, Any]:
    loop = asyncio.get_running_loop()
    n = len(names)
    with Bus(client_config([endpoint]), prefix, loop) as bus:
        hello: set[str] = set()
        answered: set[str] = set()
        current = [b""]
        waker = Waker()

        def on_answer(key: str, data: bytes) -> None:
            who = key.rsplit("/", 1)[1]
            if data == b"hello":
                hello.add(who)
            elif data[:4] == current[0]:
                answered.add(who)
            waker.set()  # the waiting loop checks what it waits for

        answers = bus.subscribe_raw(f"{prefix}/ans/*", on_answer)
        deadline = time.monotonic() + READY_S
        while len(hello) < n:
            if time.monotonic() > deadline:
                raise TimeoutError(f"floor: {n - len(hello)} of {n} processes never said hello")
            await waker.wait(0.1)
        hello.clear()
        tick_key = f"{prefix}/tick"
        repeats = 0
        periods: list[float] = []
        t0 = time.perf_counter()
        for t in range(warmup + ticks):
            if t == warmup:
                t0 = time.perf_counter()
            answered.clear()
            current[0] = t.to_bytes(4, "little")
            answers.wake_at = n  # like the world: one wake-up once every answer may be in
            start = time.perf_counter()
            bus.put_bytes(tick_key, current[0].ljust(TICK_BYTES, b"."))
            while answers.expect(lambda: n - len(answered)):
                before = len(answered)
                await waker.wait(ANSWER_WAIT_S)
                answers.flush()
                if len(answered) == before:
                    repeats += 1  # a lost answer would be a bus fault: count it and ask again
                    bus.put_bytes(tick_key, current[0].ljust(TICK_BYTES, b"."))
            if t >= warmup:
                periods.append(time.perf_counter() - start)
        elapsed = time.perf_counter() - t0
        bus.put_bytes(tick_key, b"stop")
    return {
        "ticks_per_s": round(ticks / elapsed, 1),
        "median_period_us": round(statistics.median(periods) * 1e6, 1),
        "repeats": repeats,
    }


def _run(coro: Any, loop_impl: LoopImpl) -> Any:
    if loop_impl == "uvloop":
        import uvloop

        with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
            return runner.run(coro)
    return asyncio.run(coro)


@contextlib.asynccontextmanager
async def bench_router(transport: Transport = "tcp") -> AsyncIterator[tuple[str, int]]:
    """A ``coop router`` on a free loopback port (or a unix socket), started as a run starts its own; endpoint, pid."""

    async def discard(child: ChildProcess) -> None:
        child.send_signal(signal.SIGKILL)
        await child.wait()

    # One exec, as `coop run --spawn exec` starts a router; the spawner kills it on the way out.
    async with open_spawner("exec", "bench", os.devnull, {}) as spawner:
        if transport == "tcp":
            router, endpoint = await start_router(
                lambda argv: spawner.spawn(argv, os.devnull, capture_stdout=True), discard
            )
            yield endpoint, router.pid
            return
        with tempfile.TemporaryDirectory(prefix="coop-floor-") as d:
            endpoint = f"unixsock-stream/{d}/router.sock"
            router = await spawner.spawn(router_argv(endpoint), os.devnull, capture_stdout=True)
            line = await asyncio.wait_for(router.readline(), ROUTER_READY_S)
            if not line.startswith(READY):
                await discard(router)
                raise RuntimeError(f"floor: the router did not listen on {endpoint}")
            yield endpoint, router.pid


async def stop_processes(procs: list[asyncio.subprocess.Process]) -> None:
    """Stop each by its pid, last started first: SIGTERM, then SIGKILL after 5 s."""
    for p in reversed(procs):
        if p.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                p.terminate()
        try:
            await asyncio.wait_for(p.wait(), 5)
        except TimeoutError:
            with contextlib.suppress(ProcessLookupError):
                p.kill()
            await p.wait()


async def _floor(
    n: int, ticks: int, mode: FloorMode, warmup: int, transport: Transport, loop_impl: LoopImpl
) -> dict[str, Any]:
    names = [f"c{i + 1}" for i in range(n)]
    procs: list[asyncio.subprocess.Process] = []
    async with bench_router(transport) as (endpoint, router_pid):
        prefix = f"coop/floor-{router_pid}"
        try:
            for name in names:
                procs.append(
                    await asyncio.create_subprocess_exec(
                        sys.executable, __file__, endpoint, name, mode, prefix, loop_impl
                    )
                )
            out = await _drive(endpoint, prefix, names, ticks, warmup)
            for p in procs:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(p.wait(), 10)
        finally:
            await stop_processes(procs)
    out.update({"creatures": n, "mode": mode, "ticks": ticks, "pids": [router_pid, *(p.pid for p in procs)]})
    out.update({"transport": transport, "loop": loop_impl})
    return out


def floor_run(
    n: int,
    ticks: int,
    mode: FloorMode = "loop",
    warmup: int = 100,
    transport: Transport = "tcp",
    loop_impl: LoopImpl = "asyncio",
) -> dict[str, Any]:
    """Zero-work lockstep of n answering processes through one router; ticks/s and median period."""
    return dict(_run(_floor(n, ticks, mode, warmup, transport, loop_impl), loop_impl))


def _main(argv: list[str]) -> int:
    endpoint, name, mode, prefix, *rest = argv
    loop_impl: LoopImpl = "uvloop" if rest == ["uvloop"] else "asyncio"
    if mode == "thread":
        _thread_creature(endpoint, name, prefix)
    else:
        _run(_loop_creature(endpoint, name, prefix), loop_impl)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))
