"""Helpers for integration tests: start real `coop` processes and find what they started."""

from __future__ import annotations

import json
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

COOP = [sys.executable, "-m", "coop_actors"]


def coop(
    *args: str, timeout: float = 240.0, check_json: bool = True, env: dict[str, str] | None = None
) -> tuple[int, dict[str, Any], str]:
    """Run `coop ARGS --json` to the end; returns exit code, the JSON document and stderr."""
    argv = [*COOP, *args, "--json"] if check_json else [*COOP, *args]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=timeout, env=env)
    doc: dict[str, Any] = {}
    if check_json and proc.stdout.strip():
        doc = json.loads(proc.stdout.strip().splitlines()[-1])
    return proc.returncode, doc, proc.stderr


def descendants_of_run(run_id: str) -> list[int]:
    """Pids of live processes whose command line names the run id."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if run_id in cmd and "coop_actors" in cmd:
            pids.append(int(entry.name))
    return pids


def pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


def wait_for(predicate: Any, timeout: float, what: str, poll: float = 0.02) -> Any:
    """Poll predicate until it returns something truthy; fail naming what was awaited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(poll)
    raise AssertionError(f"timed out after {timeout} s waiting for {what}")


@contextmanager
def background_run(*args: str, workdir: Path) -> Iterator[subprocess.Popen[str]]:
    """Start `coop run ARGS` in the background; always stops it (by its pid) at the end."""
    proc = subprocess.Popen(
        [*COOP, "run", *args, "--json", "--workdir", str(workdir)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(15)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout:
            proc.stdout.close()
        if proc.stderr:
            proc.stderr.close()


def registered_run(launcher_pid: int) -> dict[str, Any] | None:
    """The run registration file written by a launcher, if it is there yet."""
    from coop_actors.operator import runs_dir

    d = runs_dir()
    if not d.is_dir():
        return None
    for p in d.glob("*.json"):
        try:
            info = json.loads(p.read_text())
        except (OSError, ValueError):
            continue
        if info.get("pid") == launcher_pid:
            return dict(info)
    return None


@contextmanager
def router_on_free_port(
    argv_of: Any, scheme: str = "tcp", attempts: int = 3, ready_s: float = 20.0
) -> Iterator[tuple[subprocess.Popen[bytes], str]]:
    """A process that says ready on stdout (a router), listening on a free port; yields it and its endpoint.

    A port found free can be taken by a parallel test before the router binds it; as the launcher does,
    a router that does not say ready is stopped and another port tried. Stopped by its own pid at the end.
    """
    from protocol.transport import free_port

    for _ in range(attempts):
        endpoint = f"{scheme}/127.0.0.1:{free_port('127.0.0.1')}"
        proc = subprocess.Popen(argv_of(endpoint), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], ready_s)
        if ready and proc.stdout.readline().startswith(b"ready"):
            break
        _stop(proc)
    else:
        raise AssertionError(f"no router said ready in {attempts} attempts: {argv_of('ENDPOINT')}")
    try:
        yield proc, endpoint
    finally:
        _stop(proc)


def _stop(proc: subprocess.Popen[bytes]) -> None:
    """SIGTERM by pid, then SIGKILL if it has not gone in 10 s (and say so); its pipe closed either way."""
    try:
        if proc.poll() is None:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
                raise AssertionError(f"{proc.args!r} did not stop within 10 s of SIGTERM") from None
    finally:
        if proc.stdout is not None:
            proc.stdout.close()
