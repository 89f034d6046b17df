"""The router handshake: a router that never says ready is discarded and another port tried."""

from __future__ import annotations

import pytest

from coop_actors.router import ATTEMPTS, endpoint_on, router_argv, start_router
from protocol.errors import CoopError


class FakeRouter:
    def __init__(self, argv: list[str], first_line: bytes) -> None:
        self.argv = argv
        self.first_line = first_line

    async def readline(self) -> bytes:
        return self.first_line


async def test_a_router_that_does_not_say_ready_is_discarded_and_the_next_one_kept() -> None:
    lines = [b"", b"router: cannot listen\n", b"ready tcp/127.0.0.1:1\n"]
    started: list[FakeRouter] = []
    discarded: list[FakeRouter] = []

    async def spawn(argv: list[str]) -> FakeRouter:
        started.append(FakeRouter(argv, lines[len(started)]))
        return started[-1]

    async def discard(child: FakeRouter) -> None:
        discarded.append(child)

    child, endpoint = await start_router(spawn, discard, run_id="run-1-abc", gossip=True)
    assert child is started[2] and discarded == started[:2]
    assert child.argv == router_argv(endpoint, "run-1-abc", gossip=True)
    assert endpoint.startswith("tcp/127.0.0.1:") and child.argv[-3:] == ["--run-id", "run-1-abc", "--gossip"]


async def test_a_router_that_never_starts_is_an_error_after_every_attempt() -> None:
    discarded: list[FakeRouter] = []

    async def spawn(argv: list[str]) -> FakeRouter:
        return FakeRouter(argv, b"")

    async def discard(child: FakeRouter) -> None:
        discarded.append(child)

    with pytest.raises(CoopError, match=f"did not start after {ATTEMPTS} attempts"):
        await start_router(spawn, discard)
    assert len(discarded) == ATTEMPTS


def test_an_ipv6_router_listens_on_a_bracketed_address() -> None:
    assert endpoint_on("::1", 7447) == "tcp/[::1]:7447"
    assert endpoint_on("10.0.0.1", 7447) == "tcp/10.0.0.1:7447"
