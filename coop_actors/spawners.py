"""How the launcher starts its children: forked from a fork server (the default) or one exec each.

Both give the launcher the same handle, the part of ``asyncio.subprocess.Process`` it
uses. Exec is the baseline the benchmark measures the fork server against, and the way
out on a platform where forking a pre-imported process is not wanted.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import sys
from collections.abc import AsyncIterator
from typing import Literal, Protocol

from coop_actors.forkclient import ForkServer

__all__ = ["ChildProcess", "ExecSpawner", "Execd", "SpawnMode", "Spawner", "open_spawner"]

SpawnMode = Literal["fork", "exec"]


class ChildProcess(Protocol):
    """A started child: its pid, its exit code once known, and how to signal, await and read it."""

    pid: int

    @property
    def returncode(self) -> int | None: ...

    def send_signal(self, sig: int) -> None: ...

    async def wait(self) -> int: ...

    async def readline(self) -> bytes: ...


class Spawner(Protocol):
    async def spawn(
        self, argv: list[str], stderr_path: str, capture_stdout: bool = False, env: dict[str, str] | None = None
    ) -> ChildProcess: ...


class Execd:
    """A child started with exec, behind the ChildProcess surface."""

    def __init__(self, proc: asyncio.subprocess.Process) -> None:
        self._proc = proc
        self.pid = proc.pid

    @property
    def returncode(self) -> int | None:
        return self._proc.returncode

    def send_signal(self, sig: int) -> None:
        if self._proc.returncode is None:
            with contextlib.suppress(ProcessLookupError):
                self._proc.send_signal(sig)

    async def wait(self) -> int:
        return await self._proc.wait()

    async def readline(self) -> bytes:
        if self._proc.stdout is None:
            return b""
        return await self._proc.stdout.readline()


class ExecSpawner:
    """One exec of ``python -m coop_actors`` per child; whatever is still running at the end is killed."""

    def __init__(self, env: dict[str, str]) -> None:
        self._env = env
        self._children: list[Execd] = []

    async def spawn(
        self, argv: list[str], stderr_path: str, capture_stdout: bool = False, env: dict[str, str] | None = None
    ) -> Execd:
        with open(stderr_path, "ab") as err:
            proc = await asyncio.create_subprocess_exec(
                sys.executable,
                "-m",
                "coop_actors",
                *argv,
                stdin=asyncio.subprocess.DEVNULL,
                stdout=asyncio.subprocess.PIPE if capture_stdout else asyncio.subprocess.DEVNULL,
                stderr=err,
                env={**os.environ, **self._env, **(env or {})},
                start_new_session=True,  # a Ctrl-C reaches the launcher only
            )
        child = Execd(proc)
        self._children.append(child)
        return child

    async def _kill_all(self) -> None:
        for child in self._children:
            child.send_signal(signal.SIGKILL)
        await asyncio.gather(*(c.wait() for c in self._children))


@contextlib.asynccontextmanager
async def open_spawner(mode: SpawnMode, label: str, stderr_path: str, env: dict[str, str]) -> AsyncIterator[Spawner]:
    """The spawner of one run; on exit no child it started is left running."""
    if mode == "fork":
        async with ForkServer.open(label, stderr_path, env) as forks:
            yield forks
        return
    spawner = ExecSpawner(env)
    try:
        yield spawner
    finally:
        await spawner._kill_all()
