"""The raw Zenoh round trip between this process and a child, peer-to-peer or through a router.

``bench_fleet`` measures it beside the fleets, as the floor of one hop; ``python benchmarks/round_trip.py
MODE ENDPOINT`` is the child's side (the echo).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import statistics
import sys
import threading
import time

from floor import bench_router, stop_processes

from protocol.transport import client_config, free_port, router_config

__all__ = ["PING_TIMEOUT_S", "round_trip"]


def _echo(mode: str, endpoint: str) -> int:
    """Child side of the round-trip probe: answer every ping on bench/pong."""
    import zenoh

    conf = router_config([endpoint]) if mode == "peer" else client_config([endpoint])
    if mode == "peer":
        conf.insert_json5("mode", '"peer"')
    stop = threading.Event()
    with zenoh.open(conf) as s:
        pub = s.declare_publisher("bench/pong", congestion_control=zenoh.CongestionControl.BLOCK, express=True)

        def on_ping(sample: zenoh.Sample) -> None:
            if sample.payload.to_bytes() == b"stop":
                stop.set()
            else:
                pub.put(sample.payload.to_bytes())

        sub = s.declare_subscriber("bench/ping", on_ping)
        sys.stdout.write("ready\n")
        sys.stdout.flush()
        stop.wait(120)
        sub.undeclare()  # type: ignore[no-untyped-call]
    return 0


PING_TIMEOUT_S = 2.0


def _ping(mode: str, endpoint: str, count: int) -> dict[str, float]:
    """This process's side of the probe: count timed pings after a warm-up, each waiting for its own pong.

    Each ping carries its number and only the pong echoing it ends the wait, so a late pong never counts
    for the next ping. A ping with no pong in PING_TIMEOUT_S is counted in `timeouts` and enters the
    figures at the timeout (a bound from below), so a lossy link cannot bias the median low.
    """
    import zenoh

    if mode == "peer":
        conf = router_config([])
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("listen/endpoints", "[]")
    else:
        conf = client_config([endpoint])
    got = threading.Event()
    waiting = [-1]  # the number of the ping whose pong ends the wait (read on Zenoh's thread)

    def on_pong(sample: zenoh.Sample) -> None:
        if int.from_bytes(sample.payload.to_bytes()[:8], "big") == waiting[0]:
            got.set()

    samples: list[float] = []
    timeouts = 0
    with zenoh.open(conf) as s:
        sub = s.declare_subscriber("bench/pong", on_pong)
        pub = s.declare_publisher("bench/ping", congestion_control=zenoh.CongestionControl.BLOCK, express=True)
        for i in range(count + 200):
            payload = i.to_bytes(8, "big") + b"x" * 56
            got.clear()
            waiting[0] = i
            t0 = time.perf_counter()
            pub.put(payload)
            answered = got.wait(PING_TIMEOUT_S)
            if i >= 200:  # warm-up
                samples.append((time.perf_counter() - t0) * 1e6 if answered else PING_TIMEOUT_S * 1e6)
                timeouts += not answered
        pub.put(b"stop")
        sub.undeclare()  # type: ignore[no-untyped-call]
    samples.sort()
    return {
        "median_us": statistics.median(samples),
        "p99_us": samples[int(len(samples) * 0.99) - 1],
        "n": len(samples),
        "timeouts": timeouts,
    }


async def _round_trip(mode: str, count: int) -> dict[str, float]:
    async with contextlib.AsyncExitStack() as stack:
        if mode == "router":
            endpoint, _pid = await stack.enter_async_context(bench_router())
        else:
            endpoint = f"tcp/127.0.0.1:{free_port()}"
        echo = await asyncio.create_subprocess_exec(
            sys.executable, __file__, mode, endpoint, stdout=asyncio.subprocess.PIPE
        )
        try:
            assert echo.stdout is not None
            await echo.stdout.readline()
            # Zenoh's blocking API, off the loop: the loop only watches the children meanwhile.
            return await asyncio.to_thread(_ping, mode, endpoint, count)
        finally:
            await stop_processes([echo])


def round_trip(mode: str, count: int = 2000) -> dict[str, float]:
    """Median and p99 round trip in microseconds between this process and a child, peer-to-peer or via a router."""
    return asyncio.run(_round_trip(mode, count))


if __name__ == "__main__":
    sys.exit(_echo(sys.argv[1], sys.argv[2]))
