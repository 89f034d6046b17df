"""A run's Zenoh router: the body of its process, and the one handshake that starts it and waits until it listens."""

from __future__ import annotations

import asyncio
import os
import signal
import sys
import threading
from collections.abc import Awaitable, Callable
from typing import Any, Protocol, TypeVar

from coop_actors.exits import EXIT_FAILED, EXIT_OK
from protocol.errors import CoopError
from protocol.transport import READY, free_port, router_config

__all__ = ["ATTEMPTS", "READY", "READY_S", "endpoint_on", "router_argv", "serve_router", "start_router"]

READY_S = 10.0
CLOSE_S = 2.0  # how long a stopping router waits for its session to close
ATTEMPTS = 5


class _Lines(Protocol):
    async def readline(self) -> bytes: ...


H = TypeVar("H", bound=_Lines)


def endpoint_on(host: str, port: int, scheme: str = "tcp") -> str:
    """The TCP (or TLS) endpoint of a port on host (an IPv6 address in brackets)."""
    return f"{scheme}/[{host}]:{port}" if ":" in host else f"{scheme}/{host}:{port}"


def router_argv(
    endpoint: str,
    run_id: str | None = None,
    gossip: bool = False,
    config_file: str | None = None,
    acl: list[str] | None = None,
) -> list[str]:
    """The ``coop`` arguments that start a router listening on endpoint (enforcing the run's policy with acl)."""
    argv = ["router", "--listen", endpoint]
    if run_id is not None:
        argv += ["--run-id", run_id]
    if config_file is not None:
        argv += ["--zenoh-config", config_file]
    if acl is not None:
        argv += ["--acl", ",".join(acl)]
    return [*argv, "--gossip"] if gossip else argv


async def start_router(
    spawn: Callable[[list[str]], Awaitable[H]],
    discard: Callable[[H], Awaitable[None]],
    host: str = "127.0.0.1",
    run_id: str | None = None,
    gossip: bool = False,
    config_file: str | None = None,
    acl: list[str] | None = None,
    argv_of: Callable[[str], list[str]] | None = None,
) -> tuple[H, str]:
    """Start a router (spawn runs ``coop ARGV``, its stdout read) on a free port; the child and its endpoint.

    A port found free can be taken before the router binds it, so a router that does not say
    ready within READY_S is discarded and another port tried, ATTEMPTS times in all. With acl (the
    run's creature names), the router denies every message the run's policy does not allow. With
    argv_of, another process that says ready the same way (the world as the run's router) is started
    with the arguments argv_of gives for the endpoint.
    """
    for _attempt in range(ATTEMPTS):
        # A config file with TLS in it (a secure run's) listens on TLS only: no plain TCP endpoint at all.
        scheme = "tls" if config_file is not None and _has_tls(config_file) else "tcp"
        endpoint = endpoint_on(host, free_port(host), scheme)
        argv = argv_of(endpoint) if argv_of else router_argv(endpoint, run_id, gossip, config_file, acl)
        child = await spawn(argv)
        try:
            line = await asyncio.wait_for(child.readline(), READY_S)
        except TimeoutError:
            line = b""
        if line.startswith(READY):
            return child, endpoint
        await discard(child)
    raise CoopError(f"the router did not start after {ATTEMPTS} attempts; see its log")


def _has_tls(config_file: str) -> bool:
    try:
        with open(config_file) as f:
            return '"listen_certificate"' in f.read()
    except OSError:
        return False


def serve_router(listen: list[str], config_file: str | None, gossip: bool, access: dict[str, Any] | None = None) -> int:
    """The router process: listen on the endpoints, say ready on stdout, serve until SIGTERM or SIGINT."""
    import zenoh

    # Zenoh's threads must not take SIGTERM: a signal caught by one of them leaves the main thread asleep
    # (it wakes for signals only in its own syscalls), and the router would never stop. So the signals
    # are blocked before Zenoh starts its threads, which inherit the mask, and the main thread waits for them.
    stops = {signal.SIGTERM, signal.SIGINT}
    signal.pthread_sigmask(signal.SIG_BLOCK, stops)
    try:
        session = zenoh.open(router_config(listen, config_file, gossip=gossip, access=access))
    except zenoh.ZError as exc:
        sys.stderr.write(f"router: cannot listen on {listen}: {exc}\n")
        return EXIT_FAILED
    sys.stdout.write(f"{READY.decode()} {' '.join(listen)}\n")
    sys.stdout.flush()
    signal.sigwait(stops)
    # Nothing is left to flush once the run's other processes are gone: a close that hangs is not waited out.
    closer = threading.Thread(target=session.close, daemon=True)
    closer.start()
    closer.join(CLOSE_S)
    if closer.is_alive():
        sys.stderr.write(f"router: the session did not close within {CLOSE_S:g} s; leaving without it\n")
        sys.stderr.flush()
        os._exit(EXIT_OK)
    return EXIT_OK
