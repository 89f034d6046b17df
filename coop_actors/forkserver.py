"""A fork server: one pre-imported process that forks a fleet's children, so each starts in milliseconds.

Started with exec by the launcher before any Zenoh session exists, it imports the
creature and router code once and never opens a session or starts a thread, so a
fork of it is safe (tokio does not survive a fork; an unopened runtime has nothing to
lose). Each child sets its own title (``coop creature --run-id …``), gets its own
session, stdio and signal dispositions, and is SIGKILLed by the kernel if the server
dies. The server reaps its children and reports their exit codes, relays the lines
they print, and signals only pids it has not reaped yet, so a recycled pid is never hit.

The launcher talks to it over the server's stdin and stdout, one JSON message a line
(``forkwire``); its side is ``forkclient``. The server is handed the ``coop`` main a
child runs, so it imports no command line of its own.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import selectors
import signal
import sys
import traceback
from collections.abc import Callable

import msgspec

from coop_actors.forkwire import Exited, Output, Ready, Report, Spawn, SpawnFailed, Started, encoder, requests

__all__ = ["Main", "die_with_parent", "serve"]

_PR_SET_PDEATHSIG = 1
Main = Callable[[list[str]], int]


def die_with_parent(sig: int = signal.SIGKILL) -> None:
    """Ask the kernel to send sig to this process when its parent dies (even by SIGKILL)."""
    try:
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, sig)
    except (OSError, AttributeError):  # not Linux: the launcher's own stop still applies
        pass


def _run_child(req: Spawn, stdout_fd: int | None, main: Main, server: int) -> None:
    """In the forked child: become `coop ARGV` and never return."""
    code = 1
    try:
        os.setsid()
        die_with_parent(signal.SIGKILL)
        if os.getppid() != server:  # the fork server died between the fork and the line above: no one to die with
            os._exit(1)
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
    def __init__(self, main: Main) -> None:
        self.main = main
        self.sel = selectors.DefaultSelector()
        self.live: set[int] = set()
        self.pipes: dict[int, tuple[int, bytearray]] = {}  # read fd -> (pid, partial line)
        self.inbuf = bytearray()
        self.closing = False

    def report(self, msg: Report) -> None:
        # Straight to fd 1, never through sys.stdout: a buffer here would be copied into every fork.
        data = encoder.encode(msg) + b"\n"
        while data:
            data = data[os.write(1, data) :]

    def spawn(self, req: Spawn) -> None:
        rfd = wfd = None
        if req.capture_stdout:
            rfd, wfd = os.pipe()
        server = os.getpid()
        try:
            pid = os.fork()
        except OSError as exc:
            for fd in (rfd, wfd):
                if fd is not None:
                    os.close(fd)
            self.report(SpawnFailed(id=req.id, error=f"fork failed: {exc}"))
            return
        if pid == 0:
            _run_child(req, wfd, self.main, server)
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
            req = requests.decode(line)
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


def serve(parent_pid: int, main: Main, preload: Callable[[], None]) -> int:
    """The fork server's main: preload what children share, then fork main(argv) per request until stdin closes."""
    die_with_parent(signal.SIGKILL)
    if os.getppid() != parent_pid:  # the launcher died before the line above took effect
        return 1
    preload()
    return _Server(main).run()
