"""Campaigns on a Dask cluster of real processes: a killed worker's run is rerun elsewhere, Ctrl-C leaves nothing.

The scheduler and one worker are on host A, the other worker on host B: two network namespaces joined
by a veth pair where root is available, both on loopback otherwise (COOP_CLUSTER_TOPOLOGY=loopback
forces it). Every process is started here and stopped by its own pid; each test checks that the
processes it saw, and their ports, are gone.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pytest
from fleet import COOP, pid_alive, wait_for
from helpers.netns import netns_possible, two_namespaces

pytest.importorskip("distributed")
pytestmark = pytest.mark.integration

GRID = ("paper", "--seeds", "1..4", "--loss", "0,0.1,0.3", "--max-ticks", "300")  # 12 runs, each ~2 s
HOST_A, HOST_B = "10.78.0.1", "10.78.0.2"
SCHEDULER = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
WORKER = [sys.executable, "-m", "distributed.cli.dask_worker"]


def _netns_possible() -> bool:
    return os.environ.get("COOP_CLUSTER_TOPOLOGY", "netns") == "netns" and netns_possible()


@dataclass(frozen=True)
class Hosts:
    """How to start a process on host A or B, and each host's address."""

    a: list[str]
    b: list[str]
    addr_a: str
    addr_b: str


@pytest.fixture
def hosts() -> Iterator[Hosts]:
    """Two network namespaces joined by a veth pair (deleted afterwards), or loopback for both."""
    if not _netns_possible():
        yield Hosts([], [], "127.0.0.1", "127.0.0.1")
        return
    with two_namespaces("cc", HOST_A, HOST_B) as (a, b):
        yield Hosts(["ip", "netns", "exec", a], ["ip", "netns", "exec", b], HOST_A, HOST_B)


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
    except OSError:
        return ""


def descendants(root: int) -> dict[int, str]:
    """Every live process below root, with its command line (read before root dies: orphans move to init)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                ppid = int(Path(entry, "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(entry.name))
    found: dict[int, str] = {}
    todo = list(children.get(root, []))
    while todo:
        pid = todo.pop()
        found[pid] = _cmdline(pid)
        todo += children.get(pid, [])
    return found


def fleet_running(root: int) -> dict[int, str] | None:
    """The fleet's processes under root (the run, its fork server, router, world...), once five creatures run."""
    procs = {pid: cmd for pid, cmd in descendants(root).items() if " coop_actors " in cmd}
    return procs if sum(" creature " in cmd for cmd in procs.values()) >= 5 else None


def gone(pids: Iterable[int]) -> bool:
    return not [pid for pid in pids if pid_alive(pid)]


def scheduler_address(file: Path) -> str | None:
    try:
        return str(json.loads(file.read_text())["address"])
    except (OSError, ValueError, KeyError):
        return None  # not written yet, or half written


def ready_line(log: Path) -> str | None:
    """The line `coop cluster local` prints once its scheduler and workers are up."""
    lines = [line for line in log.read_text(errors="replace").splitlines() if line.startswith("scheduler tcp://")]
    return lines[0] if lines else None


def listening(port: int) -> bool:
    """True when something on this host's loopback still listens on port."""
    with socket.socket() as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(("127.0.0.1", port))
        except OSError:
            return True
    return False


def records(out: Path) -> list[dict[str, Any]]:
    path = out / "results.jsonl"
    return [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []


def start(argv: list[str], log: Path, tmp: Path | None = None) -> subprocess.Popen[bytes]:
    """Start argv in its own session, its output to log (and its temporary files under tmp, if given)."""
    env = None
    if tmp is not None:
        tmp.mkdir()
        env = {**os.environ, "TMPDIR": str(tmp)}  # a killed worker's unfinished run leaves its folder here
    with open(log, "wb") as f:
        return subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=f, stderr=f, start_new_session=True, env=env)


def stop(procs: list[subprocess.Popen[bytes]], sig: int = signal.SIGTERM) -> None:
    for p in procs:
        if p.poll() is None:
            p.send_signal(sig)
        try:
            p.wait(15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


@dataclass
class Cluster:
    address: str
    scheduler: subprocess.Popen[bytes]
    workers: list[subprocess.Popen[bytes]]
    logs: Path


@pytest.fixture
def cluster(hosts: Hosts, tmp_path: Path) -> Iterator[Cluster]:
    """A scheduler and a one-thread worker on host A, a one-thread worker on host B; all stopped by pid after."""
    file = tmp_path / "scheduler.json"
    sched = start([*hosts.a, *SCHEDULER, "--host", hosts.addr_a, "--port", "0", "--scheduler-file", str(file),
                   "--no-dashboard"], tmp_path / "scheduler.log")  # fmt: skip
    workers: list[subprocess.Popen[bytes]] = []
    address = ""
    try:
        address = wait_for(lambda: scheduler_address(file), 60, "the scheduler's address")
        for name, prefix, addr in (("a", hosts.a, hosts.addr_a), ("b", hosts.b, hosts.addr_b)):
            argv = [*prefix, *WORKER, address, "--nthreads", "1", "--no-nanny", "--host", addr, "--name", name]
            workers.append(start([*argv, "--no-dashboard"], tmp_path / f"worker-{name}.log", tmp_path / f"tmp-{name}"))
        for name in "ab":
            log = tmp_path / f"worker-{name}.log"
            wait_for(lambda log=log: "Registered to" in log.read_text(errors="replace"), 60, f"worker {name} to join")
        yield Cluster(address, sched, workers, tmp_path)
    finally:
        seen = {pid for w in workers for pid in descendants(w.pid)}
        stop([*workers, sched])
        wait_for(lambda: gone(seen), 15, "every process the workers started to stop")
        if address and not hosts.a:  # on loopback (a namespace's ports go with the namespace)
            port = int(address.rsplit(":", 1)[1])
            assert not listening(port), f"the scheduler's port {port} is still taken"


def test_a_killed_worker_s_run_is_rerun_elsewhere_and_the_campaign_has_each_run_once_with_the_local_digest(
    cluster: Cluster, hosts: Hosts, tmp_path: Path
) -> None:
    out = tmp_path / "on-cluster"
    # Two fleets at a time on each one-thread worker: the runs hold fleet slots, not threads.
    on_cluster = ["--cluster", cluster.address, "--fleets-per-worker", "2", "--out", str(out)]
    campaign = start([*hosts.a, *COOP, "faults", *GRID, *on_cluster], tmp_path / "campaign.log")
    try:
        victim = cluster.workers[1]  # the worker on host B
        fleet = wait_for(lambda: fleet_running(victim.pid), 60, "a fleet running on worker b")
        killed = [cmd for cmd in fleet.values() if " coop_actors run " in cmd]  # one fleet, or two
        worlds = {cmd.split("--run-id ")[1].split()[0] for cmd in fleet.values() if " world-service " in cmd}
        victim.send_signal(signal.SIGKILL)
        victim.wait()
        # Every process of its fleet stops by itself: the kernel tells the run it lost its parent.
        wait_for(lambda: gone(fleet), 30, "the killed worker's fleet to stop")
        code = campaign.wait(120)
    finally:
        stop([campaign], signal.SIGINT)
    log = (tmp_path / "campaign.log").read_text(errors="replace")
    assert code == 0, log[-3000:]
    done = records(out)
    assert len(done) == 12 and len({r["key"] for r in done}) == 12, "every run exactly once"
    assert len({r["run_id"] for r in done}) == 12, "every run its own fleet"
    assert all(r["ok"] and r["trace_digest"] for r in done)
    for line in killed:
        seed = int(line.split("--seed ")[1].split()[0])
        loss = float(line.split("--loss ")[1].split()[0]) if "--loss " in line else 0.0
        [rerun] = [r for r in done if r["seed"] == seed and r["settings"]["loss"] == loss]
        assert rerun["run_id"] not in worlds, "a killed run was run again, by another fleet"
    for r in done:  # each trace came back as bytes, where the local pool would have written it
        trace = out / "traces" / f"{r['key']}.mcap"
        assert r["trace"] == str(trace) and trace.read_bytes()[:5] == b"\x89MCAP"
    left = [p.name for p in (cluster.logs / "tmp-a").iterdir() if p.name.startswith(("coop-task-", "coop-run-"))]
    assert not left, "the worker that lived kept a run's files"
    local = tmp_path / "local"
    # The in-process engine gives a fleet's digest (tests/data/digests.json holds both to it), in a fifth of the time.
    proc = subprocess.run([*COOP, "faults", *GRID, "--engine", "inproc", "--workers", "2", "--out", str(local)],
                          capture_output=True, text=True, timeout=180)  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert {r["key"]: r["trace_digest"] for r in done} == {r["key"]: r["trace_digest"] for r in records(local)}


def test_ctrl_c_stops_a_cluster_campaign_s_fleets_resume_finishes_it_and_coop_cluster_local_stops_its_processes(
    tmp_path: Path,
) -> None:
    local = start(
        [*COOP, "cluster", "local", "--workers", "1", "--threads", "2"], tmp_path / "cluster.log", tmp_path / "tmp"
    )
    try:
        line = wait_for(lambda: ready_line(tmp_path / "cluster.log"), 90, "coop cluster local to be ready")
        address = line.split("scheduler ")[1].split()[0]
        port = int(address.rsplit(":", 1)[1])
        worker = int(line.split("(pids ")[1].split(")")[0])
        out = tmp_path / "out"
        args = [*COOP, "faults", "paper", "--seeds", "1..4", "--max-ticks", "300", "--cluster", address]
        args += ["--out", str(out)]
        campaign = start(args, tmp_path / "campaign.log")
        try:
            fleet = wait_for(lambda: fleet_running(worker), 60, "a fleet running on the worker")
            campaign.send_signal(signal.SIGINT)
            assert campaign.wait(60) == 1
        finally:
            stop([campaign], signal.SIGKILL)
        # The campaign returns only once its worker has stopped the fleet it was running.
        assert gone(fleet), "an interrupted run's fleet outlived the campaign"
        assert "--resume" in (tmp_path / "campaign.log").read_text(errors="replace")
        before = len(records(out))
        assert before < 4
        resumed = subprocess.run([*args, "--resume"], capture_output=True, text=True, timeout=120)
        assert resumed.returncode == 0, resumed.stderr[-2000:]
        keys = [r["key"] for r in records(out)]
        assert len(keys) == 4 and len(set(keys)) == 4 and f"{before} already done" in resumed.stderr
        replay = subprocess.run([*COOP, "faults", "replay", str(out), keys[0], "--cluster", address],
                                capture_output=True, text=True, timeout=120)  # fmt: skip
        assert replay.returncode == 0 and "match" in replay.stdout, replay.stdout + replay.stderr[-2000:]
        started = descendants(local.pid)
        local.send_signal(signal.SIGINT)
        assert local.wait(60) == 0
    finally:
        stop([local], signal.SIGKILL)
    wait_for(lambda: gone(started), 10, "every process of coop cluster local to stop")
    assert not listening(port), f"the scheduler's port {port} is still taken"
