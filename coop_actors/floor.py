"""The floor under a fleet's tick rate: the same lockstep with no work in it, run beside the fleet.

A driver publishes a tick and waits for every creature process's answer; each answers at
once and does nothing else. Two hand-offs are measured:

- ``loop``: the project's own. Zenoh's callback thread hands the sample to the asyncio loop
  (``Bus.subscribe_raw``, a ``Handoff``), a task woken by a ``Waker`` publishes the answer.
  Every creature and the world do this, so no fleet can tick faster than this floor.
- ``thread``: the answer is published from Zenoh's callback thread. The Zenoh edge convention
  forbids it (a callback never calls Zenoh); it shows what the hand-off costs.

Run as ``python -m coop_actors.floor ENDPOINT NAME MODE PREFIX`` for one answering process.
"""

from __future__ import annotations

import asyncio
import statistics
import subprocess
import sys
import threading
import time
from contextlib import suppress
from typing import Any, Literal

import zenoh

from protocol.transport import Bus, Waker, client_config, free_port

__all__ = ["FloorMode", "floor_run", "start_router", "stop_processes"]

FloorMode = Literal["loop", "thread"]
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


def floor_run(n: int, ticks: int, mode: FloorMode = "loop", warmup: int = 100) -> dict[str, Any]:
    """Zero-work lockstep of n answering processes through one router; ticks/s and median period."""
    port = free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    prefix = f"coop/floor-{port}"
    names = [f"c{i + 1}" for i in range(n)]
    procs: list[subprocess.Popen[Any]] = []
    try:
        start_router(endpoint, procs)
        for name in names:
            procs.append(subprocess.Popen([sys.executable, "-m", "coop_actors.floor", endpoint, name, mode, prefix]))
        out = asyncio.run(_drive(endpoint, prefix, names, ticks, warmup))
        for p in procs[1:]:
            with suppress(subprocess.TimeoutExpired):
                p.wait(10)
        out.update({"creatures": n, "mode": mode, "ticks": ticks, "pids": [p.pid for p in procs]})
        return out
    finally:
        stop_processes(procs)


def start_router(endpoint: str, procs: list[subprocess.Popen[Any]]) -> None:
    """Start a `coop router` on endpoint, add it to procs (to be stopped by pid) and wait until it listens."""
    router = subprocess.Popen(
        [sys.executable, "-m", "coop_actors", "router", "--listen", endpoint], stdout=subprocess.PIPE, text=True
    )
    procs.append(router)
    assert router.stdout is not None
    if not router.stdout.readline().startswith("ready"):
        raise RuntimeError(f"router on {endpoint} did not start")


def stop_processes(procs: list[subprocess.Popen[Any]]) -> None:
    """Stop each by its pid, last started first: SIGTERM, then SIGKILL after 5 s; close their pipes."""
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
        try:
            p.wait(5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()
        if p.stdout:
            p.stdout.close()


def _main(argv: list[str]) -> int:
    endpoint, name, mode, prefix = argv
    if mode == "thread":
        _thread_creature(endpoint, name, prefix)
    else:
        asyncio.run(_loop_creature(endpoint, name, prefix))
    return 0


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))
