"""The fork server starts fleet children as real processes, reports them, and leaves none behind."""

from __future__ import annotations

import asyncio
import os
import signal
from pathlib import Path

import pytest
from fleet import pid_alive, wait_for

from coop_actors.forkclient import ForkServer
from protocol.errors import StoppedError
from protocol.transport import free_port

pytestmark = pytest.mark.integration


def _router_args() -> list[str]:
    return ["router", "--listen", f"tcp/127.0.0.1:{free_port()}", "--run-id", "forktest-1"]


async def test_a_forked_child_runs_coop_and_its_exit_code_and_stderr_come_back(tmp_path: Path) -> None:
    err = tmp_path / "child.log"
    async with ForkServer.open("forktest-1") as forks:
        child = await forks.spawn(["trace", "info", str(tmp_path / "missing.mcap")], str(err))
        code = await asyncio.wait_for(child.wait(), 30)
    assert code != 0
    assert child.returncode == code
    assert "missing.mcap" in err.read_text()


async def test_lines_a_child_prints_are_relayed_and_it_is_titled_like_an_execd_coop(tmp_path: Path) -> None:
    async with ForkServer.open("forktest-1") as forks:
        router = await forks.spawn(_router_args(), str(tmp_path / "router.log"), capture_stdout=True)
        line = await asyncio.wait_for(router.readline(), 30)
        cmdline = Path(f"/proc/{router.pid}/cmdline").read_bytes().decode(errors="replace")
        router.send_signal(signal.SIGTERM)
        code = await asyncio.wait_for(router.wait(), 30)
    assert line.startswith(b"ready tcp/127.0.0.1:")
    assert "coop_actors router" in cmdline and "forktest-1" in cmdline
    assert code == 0


async def test_a_child_killed_by_signal_reports_the_negative_signal_number(tmp_path: Path) -> None:
    async with ForkServer.open("forktest-1") as forks:
        router = await forks.spawn(_router_args(), str(tmp_path / "router.log"), capture_stdout=True)
        await asyncio.wait_for(router.readline(), 30)
        router.send_signal(signal.SIGKILL)
        assert await asyncio.wait_for(router.wait(), 30) == -signal.SIGKILL
        assert await router.readline() == b""  # nothing more will come from it
        assert await router.readline() == b""  # and asking again does not wait


async def test_closing_the_server_stops_every_child_it_still_has(tmp_path: Path) -> None:
    async with ForkServer.open("forktest-1") as forks:
        routers = [
            await forks.spawn(_router_args(), str(tmp_path / f"r{i}.log"), capture_stdout=True) for i in range(2)
        ]
        for r in routers:
            await asyncio.wait_for(r.readline(), 30)
        server_pid = forks.pid
    assert [r.returncode for r in routers] == [-signal.SIGKILL, -signal.SIGKILL]
    assert not any(pid_alive(r.pid) for r in routers)
    assert not pid_alive(server_pid)


async def test_children_die_with_a_server_that_is_sigkilled(tmp_path: Path) -> None:
    async with ForkServer.open("forktest-1") as forks:
        router = await forks.spawn(_router_args(), str(tmp_path / "router.log"), capture_stdout=True)
        await asyncio.wait_for(router.readline(), 30)
        os.kill(forks.pid, signal.SIGKILL)
        code = await asyncio.wait_for(router.wait(), 30)  # the handle learns the server is gone
        await asyncio.to_thread(wait_for, lambda: not pid_alive(router.pid), 10, "the orphaned router to die")
        with pytest.raises(StoppedError, match="stopped"):
            await forks.spawn(_router_args(), str(tmp_path / "late.log"))
    assert code == -signal.SIGKILL
