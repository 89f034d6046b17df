"""A fork server: one pre-imported process that forks a fleet's children, so each starts in milliseconds.

Started with exec by the launcher before any Zenoh session exists, it imports the
creature and router code once and never opens a session or starts a thread, so a
fork of it is safe (tokio does not survive a fork; an unopened runtime has nothing to
lose). Each child sets its own title (``coop creature --run-id …``), gets its own
session, stdio and signal dispositions, and is SIGKILLed by the kernel if the server
dies. The server reaps its children and reports their exit codes, relays the lines
they print, and signals only pids it has not reaped yet, so a recycled pid is never hit.

The launcher talks to it over the server's stdin and stdout, one JSON message a line.
"""

from __future__ import annotations

import asyncio
import atexit
import contextlib
import os
import selectors
import signal
import sys
import traceback
from collections.abc import AsyncIterator
from typing import Any

import msgspec

from protocol.errors import CoopError, StoppedError

__all__ = ["ForkServer", "Forked", "die_with_parent", "serve"]

_PR_SET_PDEATHSIG = 1
READY_TIMEOUT_S = 10.0


def die_with_parent(sig: int = signal.SIGKILL) -> None:
    """Ask the kernel to send sig to this process when its parent dies (even by SIGKILL)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, sig)
    except (OSError, AttributeError):  # not Linux: the launcher's own stop still applies
        pass


# ---------------------------------------------------------------- the wire between launcher and server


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
_requests = msgspec.json.Decoder(Request)
_reports = msgspec.json.Decoder(Report)
_encoder = msgspec.json.Encoder()


# ---------------------------------------------------------------- server side (synchronous, one thread)


def _preload() -> None:
    # What every creature, router and recorder imports; the world adds numpy and shapely after the
    # fork, so creatures do not carry their pages in their RSS.
    import coop_actors.cli
    import coop_actors.process  # noqa: F401


def _run_child(req: Spawn, stdout_fd: int | None) -> None:
    """In the forked child: become `coop ARGV` and never return."""
    code = 1
    try:
        os.setsid()
        die_with_parent(signal.SIGKILL)
        signal.set_wakeup_fd(-1)
        signal.signal(signal.SIGCHLD, signal.SIG_DFL)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signal.signal(signal.SIGINT, signal.default_int_handler)
        devnull = os.open(os.devnull, os.O_RDWR)
        err = os.open(req.stderr, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        os.dup2(devnull, 0)
        os.dup2(stdout_fd if stdout_fd is not None else devnull, 1)
        os.dup2(err, 2)
        os.closerange(3, os.sysconf("SC_OPEN_MAX") if hasattr(os, "sysconf") else 4096)
        os.environ.update(req.env)
        sys.argv = ["coop", *req.argv]
        import setproctitle

        # Read as if it had been exec'd, so ps and pgrep -f find "coop_actors creature" as before.
        setproctitle.setproctitle(" ".join([sys.executable, "-m", "coop_actors", *req.argv]))
        from coop_actors.cli import main

        code = main(req.argv)
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    except BaseException:
        traceback.print_exc()
    finally:
        # What an exec'd interpreter does at exit (atexit handlers, logging's flush), then leave without
        # unwinding into the server's own stack.
        with contextlib.suppress(Exception):
            atexit._run_exitfuncs()
        with contextlib.suppress(Exception):
            sys.stdout.flush()
            sys.stderr.flush()
        os._exit(code)


class _Server:
    def __init__(self) -> None:
        self.sel = selectors.DefaultSelector()
        self.live: set[int] = set()
        self.pipes: dict[int, tuple[int, bytearray]] = {}  # read fd -> (pid, partial line)
        self.inbuf = bytearray()
        self.closing = False

    def report(self, msg: Report) -> None:
        # Straight to fd 1, never through sys.stdout: a buffer here would be copied into every fork.
        data = _encoder.encode(msg) + b"\n"
        while data:
            data = data[os.write(1, data) :]

    def spawn(self, req: Spawn) -> None:
        rfd = wfd = None
        if req.capture_stdout:
            rfd, wfd = os.pipe()
        try:
            pid = os.fork()
        except OSError as exc:
            for fd in (rfd, wfd):
                if fd is not None:
                    os.close(fd)
            self.report(SpawnFailed(id=req.id, error=f"fork failed: {exc}"))
            return
        if pid == 0:
            _run_child(req, wfd)
        self.live.add(pid)
        if rfd is not None and wfd is not None:
            os.close(wfd)
            os.set_blocking(rfd, False)
            self.pipes[rfd] = (pid, bytearray())
            self.sel.register(rfd, selectors.EVENT_READ, "child")
        self.report(Started(id=req.id, pid=pid))

    def relay(self, fd: int, final: bool = False) -> None:
        pid, buf = self.pipes[fd]
        while True:
            try:
                chunk = os.read(fd, 65536)
            except BlockingIOError:
                chunk = None
            if chunk:
                buf += chunk
                continue
            break
        *lines, rest = bytes(buf).split(b"\n")
        buf[:] = rest
        for line in lines:
            self.report(Output(pid=pid, line=line.decode(errors="replace")))
        if chunk == b"" or final:  # EOF, or the child is gone
            if buf:
                self.report(Output(pid=pid, line=buf.decode(errors="replace")))
            self.sel.unregister(fd)
            os.close(fd)
            del self.pipes[fd]

    def reap(self) -> None:
        while self.live:
            try:
                pid, status = os.waitpid(-1, os.WNOHANG)
            except ChildProcessError:
                return
            if pid == 0:
                return
            for fd, (owner, _) in list(self.pipes.items()):
                if owner == pid:
                    self.relay(fd, final=True)
            self.live.discard(pid)
            self.report(Exited(pid=pid, code=os.waitstatus_to_exitcode(status)))

    def handle(self, line: bytes) -> None:
        try:
            req = _requests.decode(line)
        except msgspec.DecodeError as exc:
            sys.stderr.write(f"fork-server: bad request {line[:200]!r}: {exc}\n")
            return
        if isinstance(req, Spawn):
            self.spawn(req)
        elif req.pid in self.live:
            with contextlib.suppress(ProcessLookupError):
                os.kill(req.pid, req.sig)

    def read_requests(self) -> None:
        try:
            chunk = os.read(0, 65536)
        except BlockingIOError:
            return
        if not chunk:
            self.closing = True
            return
        self.inbuf += chunk
        *lines, rest = bytes(self.inbuf).split(b"\n")
        self.inbuf[:] = rest
        for line in lines:
            if line.strip():
                self.handle(line)

    def run(self) -> int:
        wake_r, wake_w = os.pipe()
        for fd in (wake_r, wake_w, 0):
            os.set_blocking(fd, False)
        signal.set_wakeup_fd(wake_w)
        signal.signal(signal.SIGCHLD, lambda *_: None)  # a handler, so the wakeup fd hears SIGCHLD
        signal.signal(signal.SIGTERM, lambda *_: setattr(self, "closing", True))
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the launcher decides what a Ctrl-C stops
        self.sel.register(0, selectors.EVENT_READ, "requests")
        self.sel.register(wake_r, selectors.EVENT_READ, "signal")
        self.report(Ready(pid=os.getpid()))
        while not self.closing:
            for key, _ in self.sel.select(1.0):
                if key.data == "requests":
                    self.read_requests()
                elif key.data == "signal":
                    with contextlib.suppress(BlockingIOError):
                        os.read(wake_r, 4096)
                    self.reap()
                elif key.fd in self.pipes:
                    self.relay(key.fd)
            self.reap()
        # The launcher is gone or done: nothing of ours outlives it.
        for pid in self.live:
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        while self.live:
            try:
                pid, status = os.waitpid(-1, 0)
            except ChildProcessError:
                break
            self.live.discard(pid)
            with contextlib.suppress(OSError):
                self.report(Exited(pid=pid, code=os.waitstatus_to_exitcode(status)))
        return 0


def serve(parent_pid: int) -> int:
    """The fork server's main: serve spawn and kill requests until stdin closes."""
    die_with_parent(signal.SIGKILL)
    if os.getppid() != parent_pid:  # the launcher died before the line above took effect
        return 1
    _preload()
    return _Server().run()


# ---------------------------------------------------------------- launcher side (asyncio)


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
            msg = _reports.decode(line)
        except msgspec.DecodeError:
            msg = None
        if not isinstance(msg, Ready):
            raise CoopError(f"fork server {self._proc.pid} did not start (first line {line[:120]!r})")

    def send(self, req: Request) -> None:
        if self.closed or self._proc.stdin is None:
            raise StoppedError(f"fork server {self._proc.pid} is stopped")
        self._proc.stdin.write(_encoder.encode(req) + b"\n")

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
                self._dispatch(_reports.decode(line))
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
