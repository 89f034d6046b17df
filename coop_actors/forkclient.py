"""The launcher's side of the fork server: start it, ask it for children, and follow them as processes."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
from collections.abc import AsyncIterator
from typing import Any

import msgspec

from coop_actors.forkwire import (
    Exited,
    Kill,
    Output,
    Ready,
    Report,
    Request,
    Spawn,
    SpawnFailed,
    Started,
    encoder,
    reports,
)
from protocol.errors import CoopError, StoppedError

__all__ = ["ForkServer", "Forked"]

READY_TIMEOUT_S = 10.0


class Forked:
    """A child of the fork server, with the part of asyncio.subprocess.Process the launcher uses."""

    def __init__(self, server: ForkServer, pid: int) -> None:
        self._server = server
        self.pid = pid
        self.returncode: int | None = None
        self._exited: asyncio.Future[int] = asyncio.get_running_loop().create_future()
        self._lines: asyncio.Queue[bytes] = asyncio.Queue()

    def send_signal(self, sig: int) -> None:
        if self.returncode is None:
            self._server.send(Kill(pid=self.pid, sig=int(sig)))

    async def wait(self) -> int:
        return await asyncio.shield(self._exited)

    async def readline(self) -> bytes:
        """The next line the child printed (with its newline), or b"" once it has exited and printed all."""
        if self.returncode is not None and self._lines.empty():
            return b""
        return await self._lines.get()

    def _line(self, text: str) -> None:
        self._lines.put_nowait(text.encode() + b"\n")

    def _exit(self, code: int) -> None:
        self.returncode = code
        if not self._exited.done():
            self._exited.set_result(code)
        self._lines.put_nowait(b"")


class ForkServer:
    """The launcher's handle on its fork server; use ``async with ForkServer.open(label) as fs``."""

    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        self._proc = proc
        self._next_id = 0
        self._pending: dict[int, asyncio.Future[Forked]] = {}
        self._children: dict[int, Forked] = {}
        self.closed = False

    @property
    def pid(self) -> int:
        return self._proc.pid

    @classmethod
    @contextlib.asynccontextmanager
    async def open(
        cls, label: str, stderr_path: str | None = None, env: dict[str, str] | None = None
    ) -> AsyncIterator[ForkServer]:
        """Start a fork server (label names it in ps, env adds to ours); on exit stop it and its children."""
        err: Any = open(stderr_path, "ab") if stderr_path else asyncio.subprocess.DEVNULL  # noqa: SIM115
        try:
            proc = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "coop_actors",
                "fork-server",
                "--parent",
                str(os.getpid()),
                "--label",
                label,
                stdin=asyncio.subprocess.PIPE,
                stdout=asyncio.subprocess.PIPE,
                stderr=err,
                env={**os.environ, **(env or {})},
                start_new_session=True,  # a Ctrl-C reaches the launcher only
            )
        finally:
            if stderr_path:
                err.close()
        server = cls(proc)
        try:
            await server._await_ready()
            async with asyncio.TaskGroup() as tg:
                reader = tg.create_task(server._read_reports())
                try:
                    yield server
                finally:
                    await server._close()
                    await reader
        finally:
            if proc.returncode is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.kill()
                await proc.wait()

    async def _await_ready(self) -> None:
        assert self._proc.stdout is not None
        try:
            line = await asyncio.wait_for(self._proc.stdout.readline(), READY_TIMEOUT_S)
        except TimeoutError:
            line = b""
        try:
            msg = reports.decode(line)
        except msgspec.DecodeError:
            msg = None
        if not isinstance(msg, Ready):
            raise CoopError(f"fork server {self._proc.pid} did not start (first line {line[:120]!r})")

    def send(self, req: Request) -> None:
        if self.closed or self._proc.stdin is None:
            raise StoppedError(f"fork server {self._proc.pid} is stopped")
        self._proc.stdin.write(encoder.encode(req) + b"\n")

    async def spawn(
        self, argv: list[str], stderr_path: str, capture_stdout: bool = False, env: dict[str, str] | None = None
    ) -> Forked:
        """Fork a child running ``coop ARGV``; StoppedError if the server stops first."""
        self._next_id += 1
        fut: asyncio.Future[Forked] = asyncio.get_running_loop().create_future()
        self._pending[self._next_id] = fut
        self.send(Spawn(id=self._next_id, argv=argv, stderr=stderr_path, capture_stdout=capture_stdout, env=env or {}))
        assert self._proc.stdin is not None
        await self._proc.stdin.drain()
        return await fut

    def _dispatch(self, msg: Report) -> None:
        if isinstance(msg, Started):
            child = Forked(self, msg.pid)
            self._children[msg.pid] = child
            fut = self._pending.pop(msg.id, None)
            if fut is not None and not fut.done():
                fut.set_result(child)
        elif isinstance(msg, SpawnFailed):
            fut = self._pending.pop(msg.id, None)
            if fut is not None and not fut.done():
                fut.set_exception(CoopError(msg.error))
        elif isinstance(msg, Output | Exited):
            # The server reports Started before it reads or reaps that child, so the pid is known here.
            target = self._children.get(msg.pid)
            if target is None:
                return
            if isinstance(msg, Output):
                target._line(msg.line)
            else:
                target._exit(msg.code)

    async def _read_reports(self) -> None:
        assert self._proc.stdout is not None
        while True:
            line = await self._proc.stdout.readline()
            if not line:
                break
            try:
                self._dispatch(reports.decode(line))
            except msgspec.DecodeError:
                continue  # the server writes nothing else on stdout; a torn line is not ours to act on
        # The server is gone: every request still waiting fails by name, every child counts as killed.
        self.closed = True
        for fut in self._pending.values():
            if not fut.done():
                fut.set_exception(StoppedError(f"fork server {self._proc.pid} stopped before answering"))
        self._pending.clear()
        for child in self._children.values():
            if child.returncode is None:
                child._exit(-signal.SIGKILL)

    async def _close(self) -> None:
        if self._proc.stdin is not None and not self._proc.stdin.is_closing():
            self._proc.stdin.close()
        self.closed = True
        await self._proc.wait()
