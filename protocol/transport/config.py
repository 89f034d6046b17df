"""Zenoh session configurations of the project: explicit endpoints, scouting off, a short lease."""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

import zenoh

from protocol.errors import BusError

__all__ = ["LEASE_MS", "READY", "client_config", "free_port", "router_config"]

LEASE_MS = 1000  # a hung creature is noticed within about a second
READY = b"ready"  # the first line a router (or a world that is the router) prints once it listens


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port on host that was free a moment ago (the router retries if it is taken)."""
    with socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET) as s:
        s.bind((host, 0))
        return int(s.getsockname()[1])


def _base_config(config_file: str | None) -> zenoh.Config:
    if config_file:
        if not Path(config_file).is_file():
            raise BusError(f"zenoh config file {config_file!r} does not exist")
        return zenoh.Config.from_file(config_file)
    conf = zenoh.Config()
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    # Without this a router spends 500 ms scouting at open, a third of the start-up budget.
    conf.insert_json5("scouting/delay", "0")
    # Shared memory would map ~18 MB into every process for payloads of a few hundred bytes.
    conf.insert_json5("transport/shared_memory/enabled", "false")
    return conf


def client_config(
    connect: list[str],
    config_file: str | None = None,
    lease_ms: int = LEASE_MS,
    peer: bool = False,
    tls: dict[str, Any] | None = None,
) -> zenoh.Config:
    """A client session connecting to the given endpoints, multicast scouting off.

    With peer, a peer session instead: it listens on a port of its own, learns the other
    peers from the router's gossip and sends to them directly, one hop instead of two.
    A config file supplies everything else (TLS, authentication, timeouts); its own
    mode and connect endpoints win when it sets them. With tls, these ``transport/link/tls``
    settings go on top (a secure run's role whose key folder is not where ``coop keys`` wrote it).
    """
    conf = _base_config(config_file)
    for name, value in (tls or {}).items():
        conf.insert_json5(f"transport/link/tls/{name}", json.dumps(value))
    if peer and not config_file:
        conf.insert_json5("mode", '"peer"')
        conf.insert_json5("listen/endpoints", '["tcp/127.0.0.1:0"]')
        conf.insert_json5("scouting/gossip/enabled", "true")
    if not config_file or _unset(conf, "mode"):
        conf.insert_json5("mode", '"peer"' if peer else '"client"')
    if not config_file or _unset(conf, "connect/endpoints"):
        conf.insert_json5("connect/endpoints", json.dumps(connect))
    if not config_file:
        conf.insert_json5("transport/link/tx/lease", str(lease_ms))
    return conf


def router_config(
    listen: list[str], config_file: str | None = None, gossip: bool = False, access: dict[str, Any] | None = None
) -> zenoh.Config:
    """A router session listening on the given endpoints (gossiping peers to each other with gossip).

    With access, the router enforces that ``access_control`` section (see ``protocol.acl``).
    """
    conf = _base_config(config_file)
    if access is not None:
        conf.insert_json5("access_control", json.dumps(access))
    if gossip:
        conf.insert_json5("scouting/gossip/enabled", "true")
    conf.insert_json5("mode", '"router"')
    if not config_file or _unset(conf, "listen/endpoints"):
        conf.insert_json5("listen/endpoints", json.dumps(listen))
    if not config_file:
        conf.insert_json5("connect/endpoints", "[]")
    return conf


def _unset(conf: zenoh.Config, key: str) -> bool:
    """Whether a config file left key alone: empty, or Zenoh's own default (which for endpoints is a fixed port)."""
    try:
        value = json.loads(conf.get_json(key))
        default = json.loads(zenoh.Config().get_json(key))
    except (zenoh.ZError, ValueError):
        return True
    return value in (None, [], {}, "") or value == default
