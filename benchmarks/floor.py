"""The floor under a fleet's tick rate: the same lockstep with no work in it, run beside the fleet.

A driver publishes a tick and waits for every creature process's answer; each answers at
once and does nothing else. Two hand-offs are measured:

- ``loop``: the project's own. Zenoh's callback thread hands the sample to the asyncio loop
  (``Bus.subscribe_raw``, a ``Handoff``), a task woken by a ``Waker`` publishes the answer.
  Every creature and the world do this, so no fleet can tick faster than this floor.
- ``thread``: the answer is published from Zenoh's callback thread. The Zenoh edge convention
  forbids it (a callback never calls Zenoh); it shows what the hand-off costs.

More choices are measured side by side with ``floor_run(..., transport=, loop_impl=, batched=)``:

- the transport: ``tcp`` through a router on loopback, as fleets use; ``unixsock``, the same router on
  Zenoh's unix-socket stream; and two with one hop instead of two. ``peer`` is the fleet's ``--bus peer``:
  every session a peer that learns the others from the router's gossip and sends to them directly (the
  driver ticks only once the mesh is whole, or has stopped growing). ``direct`` has no router
  process: the driver's own session is the router and the answering processes are its clients.
- the event loop of the answering processes and the driver: ``asyncio``, or ``uvloop``, which the
  creature, world and recorder processes use.
- batching: with ``batched`` every put is ``express=False``, so Zenoh may send answers that meet on
  one link in one frame instead of flushing each at once.

Run as ``python benchmarks/floor.py ENDPOINT NAME MODE PREFIX LOOP TRANSPORT batched|-`` for one answering process.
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
from typing import Any, Literal, cast

import zenoh

from coop_actors.router import ATTEMPTS, READY, router_argv, start_router
from coop_actors.router import READY_S as ROUTER_READY_S
from coop_actors.spawners import ChildProcess, open_spawner
from protocol.errors import BusError
from protocol.transport import Bus, Waker, client_config, free_port, router_config

__all__ = [
    "FLOOR_TRANSPORT",
    "FLOOR_VIA",
    "OPTIONS",
    "FloorMode",
    "LoopImpl",
    "Transport",
    "bench_router",
    "floor_options",
    "floor_run",
    "option_label",
    "options_table",
    "stop_processes",
]

FloorMode = Literal["loop", "thread"]
Transport = Literal["tcp", "unixsock", "peer", "direct"]
LoopImpl = Literal["asyncio", "uvloop"]
Option = tuple[Transport, LoopImpl, bool]  # transport, event loop, batched
# What `coop bench fleet --options` compares; the last three against tcp + uvloop, which fleets use.
OPTIONS: tuple[Option, ...] = (
    ("tcp", "asyncio", False),
    ("tcp", "uvloop", False),
    ("unixsock", "asyncio", False),
    ("unixsock", "uvloop", False),
    ("tcp", "uvloop", True),
    ("peer", "uvloop", False),
    ("direct", "uvloop", False),
)
# The floor of each bus profile of a fleet: the same hops (a fleet runs on uvloop, so its floor does too).
FLOOR_TRANSPORT: dict[str, Transport] = {"router": "tcp", "world": "direct", "peer": "peer"}
FLOOR_VIA = {"router": "the router", "world": "the driver's session as router", "peer": "peer links"}
TICK_BYTES = 64
ANSWER_BYTES = 44
READY_S = 60.0  # 50 processes importing zenoh on two busy cores take a while
ANSWER_WAIT_S = 2.0
MESH_SETTLE_S = 3.0


def _answer(tick: bytes, name: bytes) -> bytes:
    return (tick[:4] + name).ljust(ANSWER_BYTES, b".")


def _hello(session: zenoh.Session, transport: Transport) -> bytes:
    """Here I am; a peer adds how many peers it holds a direct link to (the driver waits for a full mesh)."""
    return b"hello%d" % len(session.info.peers_zid()) if transport == "peer" else b"hello"


def _config(transport: Transport, endpoint: str) -> zenoh.Config:
    """A session behind the router (or the driver's, with ``direct``): a client, or with ``peer`` a peer."""
    return client_config([endpoint], peer=transport == "peer")


def _thread_creature(endpoint: str, name: str, prefix: str, transport: Transport, express: bool) -> None:
    stop, ticked = threading.Event(), threading.Event()
    me = name.encode()
    with zenoh.open(_config(transport, endpoint)) as s:
        pub = s.declare_publisher(
            f"{prefix}/ans/{name}", congestion_control=zenoh.CongestionControl.BLOCK, express=express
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
            pub.put(_hello(s, transport))  # until the driver's first tick; then answers say we are here
        stop.wait()
        sub.undeclare()  # type: ignore[no-untyped-call]


async def _loop_creature(endpoint: str, name: str, prefix: str, transport: Transport, express: bool) -> None:
    loop = asyncio.get_running_loop()
    me = name.encode()
    key = f"{prefix}/ans/{name}"
    with Bus(_config(transport, endpoint), prefix, loop) as bus:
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
                    bus.put_bytes(key, _hello(bus.session, transport))
                await waker.wait(0.05)
                continue
            started = True
            data = ticks.pop(0)
            if data == b"stop":
                return
            bus.put_bytes(key, _answer(data, me), express)


def _cpu_s(pid: int | None) -> float:
    """CPU seconds a process has used, user and system (0 without one)."""
    if pid is None:
        return 0.0
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


async def _hellos(bus: Bus, hello: dict[str, int], n: int, peers: bool, waker: Waker) -> int | None:
    """Wait for every process's hello; for peers, return how many lack a link to some peer when ticking starts."""
    # Until the gossip has made the links, a peer reaches the driver through the router, and links being
    # made take CPU: peers tick once the driver links to all and the mesh is whole, or has made no link
    # for MESH_SETTLE_S (at 50 peers one link was sometimes never made).
    deadline = time.monotonic() + READY_S
    seen, since = "", time.monotonic()
    while len(hello) < n or peers:
        if len(hello) == n and len(bus.session.info.peers_zid()) >= n:
            if seen != (now := repr(sorted(hello.items()))):
                seen, since = now, time.monotonic()
            if min(hello.values()) >= n or time.monotonic() - since > MESH_SETTLE_S:
                return sum(k < n for k in hello.values())
        if time.monotonic() > deadline:
            raise TimeoutError(f"floor: {n - len(hello)} of {n} processes never said hello (or linked directly)")
        await waker.wait(0.1)
    return None


async def _drive(
    bus: Bus,
    n: int,
    ticks: int,
    warmup: int,
    option: Option,
    router: int | None,
    router_gone: bool,
    answering: list[int] | None = None,
) -> dict[str, Any]:
    prefix, express, peers = bus.run_id, not option[2], option[0] == "peer"
    hello: dict[str, int] = {}  # who said hello, and how many direct peer links it has
    answered: set[str] = set()
    current, samples = [b""], [0]
    waker = Waker()

    def on_answer(key: str, data: bytes) -> None:
        who = key.rsplit("/", 1)[1]
        if data.startswith(b"hello"):
            hello[who] = int(data[5:] or 0)
        else:
            samples[0] += 1  # more than n a tick would mean a copy came a second way too
            if data[:4] == current[0]:
                answered.add(who)
        waker.set()  # the waiting loop checks what it waits for

    answers = bus.subscribe_raw(f"{prefix}/ans/*", on_answer)
    unmeshed = await _hellos(bus, hello, n, peers, waker)
    if router_gone and router is not None:
        os.kill(router, signal.SIGKILL)  # from here on, whatever arrives went peer to peer
        router = None
    hello.clear()
    tick_key, repeats = f"{prefix}/tick", 0
    periods: list[float] = []
    t0 = cpu0 = router0 = 0.0
    pids = answering or []
    answer0: list[float] = []
    for t in range(warmup + ticks):
        if t == warmup:
            t0, cpu0, router0, samples[0] = time.perf_counter(), time.process_time(), _cpu_s(router), 0
            answer0 = [_cpu_s(p) for p in pids]
        answered.clear()
        current[0] = t.to_bytes(4, "little")
        answers.wake_at = n  # like the world: one wake-up once every answer may be in
        start = time.perf_counter()
        bus.put_bytes(tick_key, current[0].ljust(TICK_BYTES, b"."), express)
        while answers.expect(lambda: n - len(answered)):
            before = len(answered)
            await waker.wait(ANSWER_WAIT_S)
            answers.flush()
            if len(answered) == before:
                repeats += 1  # a lost answer would be a bus fault: count it and ask again
                bus.put_bytes(tick_key, current[0].ljust(TICK_BYTES, b"."), express)
        if t >= warmup:
            periods.append(time.perf_counter() - start)
    elapsed = time.perf_counter() - t0
    out = {
        "ticks_per_s": round(ticks / elapsed, 1),
        "median_period_us": round(statistics.median(periods) * 1e6, 1),
        "repeats": repeats,
        "answers_per_tick": round(samples[0] / ticks, 2),
        "driver_cpu_us_per_tick": round((time.process_time() - cpu0) / ticks * 1e6, 1),
        # What one answering process spends a tick doing nothing but take the tick and answer it.
        "answer_cpu_us_per_tick": (
            round(statistics.median(_cpu_s(p) - c for p, c in zip(pids, answer0, strict=True)) / ticks * 1e6, 1)
            if pids
            else None
        ),
        # About zero for a router that carries nothing: with `peer`, a sign that every message took one hop.
        "router_cpu_us_per_tick": round((_cpu_s(router) - router0) / ticks * 1e6, 1) if router else None,
        "unmeshed": unmeshed,
    }
    bus.put_bytes(tick_key, b"stop")
    return out


def _run(coro: Any, loop_impl: LoopImpl) -> Any:
    if loop_impl == "uvloop":
        import uvloop

        with asyncio.Runner(loop_factory=uvloop.new_event_loop) as runner:
            return runner.run(coro)
    return asyncio.run(coro)


@contextlib.asynccontextmanager
async def bench_router(transport: Transport = "tcp") -> AsyncIterator[tuple[str, int]]:
    """A ``coop router`` on a free loopback port (or a unix socket; gossiping for ``peer``) as a run starts it."""

    async def discard(child: ChildProcess) -> None:
        child.send_signal(signal.SIGKILL)
        await child.wait()

    # One exec, as `coop run --spawn exec` starts a router; the spawner kills it on the way out.
    async with open_spawner("exec", "bench", os.devnull, {}) as spawner:
        if transport != "unixsock":
            router, endpoint = await start_router(
                lambda argv: spawner.spawn(argv, os.devnull, capture_stdout=True), discard, gossip=transport == "peer"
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


def _driver_as_router(prefix: str) -> tuple[Bus, str]:
    """The driver's bus opened as a router on a free port (another try if the port was taken meanwhile)."""
    for _attempt in range(ATTEMPTS):
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        with contextlib.suppress(BusError):
            return Bus(router_config([endpoint]), prefix).__enter__(), endpoint
    raise BusError(f"floor: the driver could not listen after {ATTEMPTS} attempts")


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


async def _floor(n: int, ticks: int, mode: FloorMode, warmup: int, option: Option, router_gone: bool) -> dict[str, Any]:
    transport, loop_impl, batched = option
    procs: list[asyncio.subprocess.Process] = []
    async with contextlib.AsyncExitStack() as stack:
        router_pid: int | None = None
        if transport == "direct":
            bus, endpoint = _driver_as_router(f"coop/floor-{os.getpid()}")
            stack.callback(bus.close)
        else:
            endpoint, router_pid = await stack.enter_async_context(bench_router(transport))
            bus = stack.enter_context(Bus(_config(transport, endpoint), f"coop/floor-{router_pid}"))
        try:
            for i in range(n):
                argv = [endpoint, f"c{i + 1}", mode, bus.run_id, loop_impl, transport, "batched" if batched else "-"]
                procs.append(await asyncio.create_subprocess_exec(sys.executable, __file__, *argv))
            out = await _drive(bus, n, ticks, warmup, option, router_pid, router_gone, [p.pid for p in procs])
            for p in procs:
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(p.wait(), 10)
        finally:
            await stop_processes(procs)
    pids = [p for p in (router_pid, *(p.pid for p in procs)) if p is not None]
    out |= {"creatures": n, "mode": mode, "ticks": ticks, "pids": pids}
    return out | {"transport": transport, "loop": loop_impl, "batched": batched}


def floor_run(
    n: int,
    ticks: int,
    mode: FloorMode = "loop",
    warmup: int = 100,
    transport: Transport = "tcp",
    loop_impl: LoopImpl = "asyncio",
    batched: bool = False,
    router_gone: bool = False,
) -> dict[str, Any]:
    """Zero-work lockstep of n answering processes; ticks/s, median period, CPU a tick and answers a tick."""
    # With router_gone (`peer` only) the router is killed once the links are up: a lockstep that
    # still completes sent every message peer to peer.
    option: Option = (transport, loop_impl, batched)
    return dict(_run(_floor(n, ticks, mode, warmup, option, router_gone), loop_impl))


def option_label(option: Option) -> str:
    """How a table names an option: ``tcp + uvloop``, ``tcp + uvloop, batched``."""
    return f"{option[0]} + {option[1]}" + (", batched" if option[2] else "")


def floor_options(sizes: list[int], ticks: int, repeat: int) -> list[dict[str, Any]]:
    """The loop floor under every option in OPTIONS, medians over repeats, beside tcp + asyncio and tcp + uvloop."""
    rows: list[dict[str, Any]] = []
    for n in sizes:
        runs: dict[Option, list[dict[str, Any]]] = {o: [] for o in OPTIONS}
        for r in range(repeat):
            # Every option once a round, forward then backward: a drift in the machine's load falls on all alike.
            for o in OPTIONS if r % 2 == 0 else OPTIONS[::-1]:
                runs[o].append(floor_run(n, ticks, "loop", transport=o[0], loop_impl=o[1], batched=o[2]))
        med = {o: statistics.median(x["ticks_per_s"] for x in runs[o]) for o in OPTIONS}
        for o in OPTIONS:
            tps = [x["ticks_per_s"] for x in runs[o]]
            router = [x["router_cpu_us_per_tick"] for x in runs[o] if x["router_cpu_us_per_tick"] is not None]
            row = {"creatures": n, "option": option_label(o), "transport": o[0], "loop": o[1], "batched": o[2]}
            row |= {"ticks_per_s": round(med[o], 1), "runs": tps, "spread": [min(tps), max(tps)]}
            row["over_tcp_asyncio"] = round(med[o] / med["tcp", "asyncio", False], 2)
            row["over_tcp_uvloop"] = round(med[o] / med["tcp", "uvloop", False], 2)
            row["repeats"] = sum(x["repeats"] for x in runs[o])  # ticks re-sent after an answer went missing
            row["answers_per_tick"] = statistics.median(x["answers_per_tick"] for x in runs[o])
            row["driver_cpu_us_per_tick"] = statistics.median(x["driver_cpu_us_per_tick"] for x in runs[o])
            row["router_cpu_us_per_tick"] = statistics.median(router) if router else None
            row["unmeshed"] = max((x["unmeshed"] or 0 for x in runs[o]), default=0) if o[0] == "peer" else None
            rows.append(row)
    return rows


def options_table(rows: list[dict[str, Any]]) -> list[str]:
    """The options as a Markdown table: a row per size, a column per option (median, ratio to tcp + uvloop, spread)."""
    labels = [option_label(o) for o in OPTIONS]
    lines = ["| processes | " + " | ".join(labels) + " |", "|---" * (len(labels) + 1) + "|"]
    for n in dict.fromkeys(r["creatures"] for r in rows):
        cells = [
            f"{r['ticks_per_s']:,.1f} ({r['over_tcp_uvloop']:.2f}x; {r['spread'][0]:,.0f}-{r['spread'][1]:,.0f})"
            for r in rows
            if r["creatures"] == n
        ]
        lines.append(f"| {n} | " + " | ".join(cells) + " |")
    return lines


def _main(argv: list[str]) -> int:
    endpoint, name, mode, prefix, loop_name, transport_name, express_name = argv
    loop_impl, transport = cast("LoopImpl", loop_name), cast("Transport", transport_name)
    express = express_name != "batched"
    if mode == "thread":
        _thread_creature(endpoint, name, prefix, transport, express)
    else:
        _run(_loop_creature(endpoint, name, prefix, transport, express), loop_impl)
    return 0


if __name__ == "__main__":
    raise SystemExit(_main(sys.argv[1:]))
