"""The fork server's wire: the launcher's requests and the server's reports, one JSON message a line."""

from __future__ import annotations

import msgspec

__all__ = [
    "Exited",
    "Kill",
    "Output",
    "Ready",
    "Report",
    "Request",
    "Spawn",
    "SpawnFailed",
    "Started",
    "encoder",
    "reports",
    "requests",
]


class Spawn(msgspec.Struct, frozen=True, tag=True):
    """Fork a child that runs ``coop ARGV`` with stderr appended to a file."""

    id: int
    argv: list[str]
    stderr: str
    capture_stdout: bool = False
    env: dict[str, str] = {}


class Kill(msgspec.Struct, frozen=True, tag=True):
    """Send sig to pid if it is a live child of the server."""

    pid: int
    sig: int


class Ready(msgspec.Struct, frozen=True, tag=True):
    pid: int


class Started(msgspec.Struct, frozen=True, tag=True):
    id: int
    pid: int


class SpawnFailed(msgspec.Struct, frozen=True, tag=True):
    id: int
    error: str


class Output(msgspec.Struct, frozen=True, tag=True):
    pid: int
    line: str


class Exited(msgspec.Struct, frozen=True, tag=True):
    pid: int
    code: int  # as subprocess gives it: negative for a signal


Request = Spawn | Kill
Report = Ready | Started | SpawnFailed | Output | Exited
requests = msgspec.json.Decoder(Request)
reports = msgspec.json.Decoder(Report)
encoder = msgspec.json.Encoder()
