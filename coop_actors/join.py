"""``coop join ENDPOINT --name NAME``: a creature on another host joins a live run, learning the run over Zenoh.

The run's world answers a query on ``coop/*/ctl/run`` with the run's id, seed, resolved scenario and
clock (``protocol.control.RunInfo``), so nothing but the router's endpoint (and, for a secure run,
the creature's own key folder) has to reach the other host.
"""

from __future__ import annotations

import argparse
import re
import time
from pathlib import Path
from typing import Any

from coop_actors.exits import EXIT_OK, one_line
from protocol.errors import BusError, DecodeError, ScenarioError

__all__ = ["JOIN_COMMANDS", "add_join_parser", "check_endpoint", "fetch_run_info"]

WAIT_S = 30.0  # a creature may be started before the world is up: it asks until then
# Zenoh's link protocols; the IP ones need a port.
PROTOCOLS = ("tcp", "udp", "tls", "quic", "ws", "unixsock-stream", "unixpipe", "serial", "vsock")
_IP = ("tcp", "udp", "tls", "quic", "ws")


def check_endpoint(text: str, option: str = "ENDPOINT") -> str:
    """A Zenoh endpoint as typed, checked for its form PROTOCOL/ADDRESS before Zenoh sees it."""
    proto, slash, address = text.partition("/")
    why = ""
    if not slash or not address or not re.fullmatch(r"[^\s?#]+([?#]\S*)?", address):
        why = "the form is PROTOCOL/ADDRESS"
    elif proto not in PROTOCOLS:
        why = f"no protocol {proto!r} (one of {', '.join(PROTOCOLS)})"
    elif proto in _IP and not re.search(r":\d{1,5}([?#]|$)", address):
        why = "the address needs a port, HOST:PORT"
    if why:
        raise ScenarioError(f"{option} {text!r} is not a Zenoh endpoint: {why}, e.g. tcp/10.0.0.1:7447")
    return text


def fetch_run_info(endpoint: str, tls: dict[str, Any] | None, run: str | None, timeout_s: float = WAIT_S) -> Any:
    """The RunInfo of the run behind endpoint (of run, if given; over TLS with tls), asked until timeout_s."""
    import msgspec
    import zenoh

    from protocol.keys import ANY_RUN_INFO, Keys
    from protocol.runinfo import RunInfo
    from protocol.transport import client_config

    key = Keys(run).run_info if run else ANY_RUN_INFO
    try:
        session = zenoh.open(client_config([endpoint], tls=tls))
    except zenoh.ZError as exc:
        raise BusError(f"cannot reach the run's router at {endpoint}: {one_line(exc)}") from None
    deadline = time.monotonic() + timeout_s
    with session:
        while time.monotonic() < deadline:
            infos = []
            for reply in session.get(key, timeout=1.0):
                if reply.ok is None:
                    continue
                try:
                    infos.append(msgspec.msgpack.decode(reply.ok.payload.to_bytes(), type=RunInfo))
                except msgspec.DecodeError as exc:
                    raise DecodeError("malformed", f"run settings from {reply.ok.key_expr}: {exc}") from None
            if len(infos) > 1:
                ids = ", ".join(sorted(i.run_id for i in infos))
                raise ScenarioError(f"{endpoint} serves {len(infos)} runs ({ids}); name one with --run")
            if infos:
                return infos[0]
            time.sleep(0.2)  # a retry interval while the world starts, not synchronisation
    raise BusError(f"no run answered at {endpoint} within {timeout_s:g} s")


def add_join_parser(sub: Any) -> None:
    """The ``join`` sub-command."""
    p = sub.add_parser("join", help="start one creature of a live run on this host (the run's --remote creature)")
    p.add_argument("endpoint", metavar="ENDPOINT", help="the run's router, e.g. tls/10.0.0.1:7447")
    p.add_argument("--name", required=True, help="the creature this process is")
    p.add_argument("--inc", type=int, default=1, help="its incarnation (default 1)")
    p.add_argument("--run", default=None, help="the run id, if the router serves more than one")
    p.add_argument(
        "--secure", default=None, metavar="DIR", help="a folder with the run's ca.pem and this creature's .key and .pem"
    )
    p.add_argument("--wait", type=float, default=WAIT_S, metavar="S", help="how long to wait for the run to answer")


def _cmd_join(args: argparse.Namespace) -> int:
    import structlog

    from coop_actors.process import CreatureOptions, run_creature
    from coop_actors.roles import run_role
    from protocol.keys import check_name, check_run_id

    check_endpoint(args.endpoint)
    name = check_name(args.name)
    if args.run is not None:
        check_run_id(args.run)
    if args.inc < 1:
        raise ScenarioError(f"--inc: {args.inc} must be >= 1")
    tls = None
    if args.secure is not None:
        from coop_actors.keys import check_folder, tls_settings

        # Only this creature's pair and the authority need be on this host, anywhere: the config is built here.
        check_folder(Path(args.secure), [name], configs=False)
        tls = tls_settings(Path(args.secure).resolve(), name)
    info = fetch_run_info(args.endpoint, tls, args.run, args.wait)
    names = [c.name for c in info.scenario.creatures]
    if name not in names:
        raise ScenarioError(f"--name {name!r}: run {info.run_id} has no creature {name!r} ({', '.join(names)})")
    opts = CreatureOptions(info.run_id, name, args.inc, info.seed, [args.endpoint], realtime=info.realtime, tls=tls)
    structlog.contextvars.bind_contextvars(run=info.run_id, creature=name)
    run_role(run_creature(opts, info.scenario), "." + name)
    return EXIT_OK


JOIN_COMMANDS = {"join": _cmd_join}
