"""The launcher: starts a router, the world service and one process per creature, and stops them all.

Children are forked by the run's fork server (one exec, then a few milliseconds a child;
no process forks after opening a Zenoh session) and stopped by their own pid: on the end
of the run, on Ctrl-C, and when the world or router dies.
"""

from __future__ import annotations

import asyncio
import contextlib
import os
import secrets
import shlex
import shutil
import signal
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import msgspec
import structlog

from coop_actors.operator import register_run, unregister_run
from coop_actors.router import READY_S, start_router
from coop_actors.spawners import ChildProcess, Spawner, SpawnMode, open_spawner
from protocol.acl import access_control, format_policy
from protocol.codec import proc_codec
from protocol.errors import CoopError
from protocol.keys import Keys
from protocol.messages import ProcDone, ProcRequest
from protocol.scenario import Scenario
from protocol.summary import ProcessInfo, RunSummary
from protocol.transport import Bus, client_config
from world_service.service import read_summary

__all__ = ["Child", "RunConfig", "launch", "new_run_id", "reproduce_command"]

log = structlog.get_logger("coop.launcher")

STOP_GRACE_S = 3.0
AUDIT_RECORD = "audit.mcap"  # a run without a trace is recorded here in its work folder for the checkers, then deleted
ROUTER_STOP_S = 10.0
# One tokio worker per Zenoh runtime pool: a fleet has dozens of processes on a few cores, and fewer
# threads per process means fewer context switches on every tick (measured: ~30-40% more ticks/s).
ZENOH_RUNTIME = (
    "(app: (worker_threads: 1), acc: (worker_threads: 1), tx: (worker_threads: 1),"
    " rx: (worker_threads: 1), net: (worker_threads: 1))"
)


BusProfile = Literal["router", "peer", "world"]


def new_run_id(scenario: str, seed: int) -> str:
    """A run id unique on this machine: scenario, seed and a random suffix."""
    base = "".join(ch if ch.isalnum() else "-" for ch in scenario.lower())[:20].strip("-") or "run"
    return f"{base}-{seed}-{secrets.token_hex(3)}"


@dataclass(slots=True)
class RunConfig:
    """Everything `coop run` needs to start a fleet."""

    scenario: Scenario
    seed: int
    run_id: str
    argv: list[str] = field(default_factory=list)  # the options that reproduce this run
    realtime_hz: float = 0.0
    config_file: str | None = None
    trace: str | None = None
    audit: bool = True  # without a trace, record to the work folder for the checkers (off: a bare fleet's benchmark)
    workdir: str | None = None
    keep_workdir: bool = False
    spawn: SpawnMode = "fork"  # fork children from a fork server, or exec each (the slower baseline)
    bus: BusProfile = "world"  # clients of the world as router, of a router process, or peers sending directly
    listen_host: str = "127.0.0.1"  # the router's address; another one lets creatures on other hosts in
    remote: tuple[str, ...] = ()  # creatures started on other hosts, by whoever runs them there
    secure: str | None = None  # a `coop keys` folder: the router on mutual TLS, each process on its role's key


@dataclass(slots=True)
class Child:
    """A child process the launcher owns."""

    name: str
    proc: ChildProcess
    role: str
    log_path: str
    exit_code: int | None = None

    @property
    def pid(self) -> int:
        return self.proc.pid

    async def readline(self) -> bytes:
        return await self.proc.readline()


def reproduce_command(cfg: RunConfig) -> str:
    """The one line that reruns this run: every fault option it had (--kind and --reorder too), quoted for a shell."""
    return shlex.join(["coop", "run", *cfg.argv])


class Fleet:
    """The children of one run and the launcher's side of process faults."""

    def __init__(self, cfg: RunConfig, workdir: Path, spawner: Spawner) -> None:
        self.cfg = cfg
        self.spawner = spawner
        self.workdir = workdir
        self.children: list[Child] = []
        self.scenario_path = workdir / "scenario.json"
        self.summary_path = workdir / "summary.json"
        self.scenario_path.write_bytes(msgspec.json.encode(cfg.scenario))
        self.endpoint = ""
        self.log = log.bind(run=cfg.run_id)

    async def _spawn(self, name: str, role: str, args: list[str], stdout: bool = False) -> Child:
        log_path = self.workdir / f"{name}.log"
        # Each child leads its own session: a Ctrl-C reaches the launcher only, which stops children by pid.
        proc = await self.spawner.spawn(args, str(log_path), capture_stdout=stdout)
        child = Child(name, proc, role, str(log_path))
        self.children.append(child)
        return child

    async def _discard(self, child: Child) -> None:
        """A listener that never said ready: stopped by its pid and forgotten, so another port is tried."""
        await self._stop(child)
        self.children.remove(child)

    async def start_router(self) -> None:
        async def spawn(argv: list[str]) -> Child:
            return await self._spawn("router", "router", argv, stdout=True)

        _child, self.endpoint = await start_router(
            spawn,
            self._discard,
            self.cfg.listen_host,
            self.cfg.run_id,
            gossip=self.cfg.bus == "peer",
            # Only a secure run's router opens with a config of its own; --zenoh-config is for the sessions.
            config_file=self.role_config("router") if self.cfg.secure else None,
            acl=[c.name for c in self.cfg.scenario.creatures] if self.cfg.secure else None,
        )

    def role_config(self, role: str) -> str | None:
        """The Zenoh config a role's session opens with: its own mutual-TLS one in a secure run."""
        if self.cfg.secure:
            return str(Path(self.cfg.secure) / f"{role}.json5")
        return self.cfg.config_file

    def _common(self, role: str) -> list[str]:
        args = [
            "--run-id",
            self.cfg.run_id,
            "--scenario",
            str(self.scenario_path),
            "--seed",
            str(self.cfg.seed),
            "--connect",
            self.endpoint,
        ]
        config = self.role_config(role)
        if config:
            args += ["--zenoh-config", config]
        if self.cfg.bus == "peer":
            args.append("--peer")
        return args

    def _world_argv(self, launch_time: float) -> list[str]:
        args = [
            "world-service",
            *self._common("world"),
            "--summary",
            str(self.summary_path),
            "--launch-time",
            repr(launch_time),
        ]
        if self.cfg.realtime_hz:
            args += ["--realtime", str(self.cfg.realtime_hz)]
        return [*args, "--recorded"] if self.cfg.trace or self.cfg.audit else args  # a recorder takes every frame

    async def start_world(self, launch_time: float) -> Child:
        return await self._spawn("world", "world", self._world_argv(launch_time))

    async def start_world_router(self, launch_time: float) -> Child:
        """The world bus profile: the world's session is the run's router, on a free port, started first."""

        async def spawn(argv: list[str]) -> Child:
            return await self._spawn("world", "world", argv, stdout=True)

        def argv_of(endpoint: str) -> list[str]:
            self.endpoint = endpoint  # the role's own --connect (which every process is given) names it too
            return [*self._world_argv(launch_time), "--listen", endpoint]

        child, self.endpoint = await start_router(spawn, self._discard, self.cfg.listen_host, argv_of=argv_of)
        return child

    async def start_creature(self, name: str, inc: int) -> Child:
        args = ["creature", *self._common(name), "--name", name, "--inc", str(inc)]
        if self.cfg.realtime_hz:
            args += ["--realtime"]
        return await self._spawn(f"{name}.{inc}", "creature", args)

    def remote_command(self, name: str) -> list[str]:
        """The command that starts creature name on another host: it learns the run from the run itself."""
        args = ["coop", "join", self.endpoint, "--name", name, "--run", self.cfg.run_id]
        if self.cfg.secure:
            # That host needs ca.pem, <name>.key and <name>.pem in a folder of its own: say where they are here.
            args += ["--secure", self.cfg.secure]
        return args

    async def start_recorder(self, path: str) -> Child:
        args = ["record", *self._common("recorder"), "--out", path, "--realtime", str(self.cfg.realtime_hz)]
        return await self._spawn("recorder", "recorder", args, stdout=True)

    def find(self, name: str, inc: int) -> Child | None:
        for c in self.children:
            if c.name == f"{name}.{inc}":
                return c
        return None

    async def on_proc(self, bus: Bus, keys: Keys, msg: ProcRequest) -> None:
        """Carry out a process fault the world asked for, then confirm it."""
        ok, pid = True, 0
        if msg.action == "kill":
            for c in self.children:
                if c.role == "creature" and c.name.split(".")[0] == msg.creature and c.proc.returncode is None:
                    pid = c.pid
                    c.proc.send_signal(signal.SIGKILL)
                    c.exit_code = await c.proc.wait()
        else:
            child = await self.start_creature(msg.creature, msg.new_inc)
            pid = child.pid
        done = ProcDone(
            run=self.cfg.run_id,
            sender="launcher",
            inc=0,
            seq=msg.seq,
            tick=msg.tick,
            action=msg.action,
            creature=msg.creature,
            ok=ok,
            pid=pid,
        )
        bus.put(keys.proc, done)

    async def _stop(self, child: Child, grace_s: float = STOP_GRACE_S) -> None:
        if child.proc.returncode is None:
            try:
                child.proc.send_signal(signal.SIGTERM)
                child.exit_code = await asyncio.wait_for(child.proc.wait(), grace_s)
            except TimeoutError:
                self.log.warning("stop_escalated", child=child.name, pid=child.pid, grace_s=grace_s)
                child.proc.send_signal(signal.SIGKILL)
                child.exit_code = await child.proc.wait()
        else:
            child.exit_code = child.proc.returncode

    async def stop_all(self, grace_s: float = STOP_GRACE_S) -> None:
        """Let creatures and world end by themselves for grace_s, then stop what is left, router last."""
        others = [c for c in self.children if c.role != "router"]
        deadline = time.monotonic() + grace_s
        for c in others:
            if c.proc.returncode is None:
                with contextlib.suppress(TimeoutError):
                    c.exit_code = await asyncio.wait_for(c.proc.wait(), max(0.01, deadline - time.monotonic()))
        await asyncio.gather(*(self._stop(c) for c in others))
        for c in self.children:
            if c.role == "router":
                # Stopped last, with nothing left to wait on it: a router slow to close on a loaded machine
                # gets longer before SIGKILL, which the campaign's no_exception checker would report.
                await self._stop(c, ROUTER_STOP_S)
        for c in self.children:
            c.exit_code = c.proc.returncode


async def _run_fleet(fleet: Fleet, launch_time: float, interrupted: asyncio.Event, record: str | None) -> None:
    """Start router, recorder (if record), world and creatures; return when the run has ended and all have stopped."""
    cfg = fleet.cfg
    world: Child | None = None
    if cfg.secure and cfg.bus != "router":
        raise CoopError(f"a secure run's router enforces its access policy: bus {cfg.bus!r} has none")
    if cfg.bus == "world":
        world = await fleet.start_world_router(launch_time)
    else:
        await fleet.start_router()
    if cfg.secure:
        sys.stderr.write(f"secure run: the router listens on {fleet.endpoint} (mutual TLS, keys in {cfg.secure})\n")
        sys.stderr.flush()
        # The policy the router enforces, for whoever reads the run's folder (deploy/secure explains it).
        policy = access_control(cfg.run_id, [c.name for c in cfg.scenario.creatures])
        (fleet.workdir / "policy.json").write_text(format_policy(policy))
    elif cfg.listen_host != "127.0.0.1":
        # Another host's creature needs this to join, with or without --remote.
        sys.stderr.write(f"the router listens on {fleet.endpoint} (coop join {fleet.endpoint} --name NAME)\n")
        sys.stderr.flush()
    register_run(cfg.run_id, fleet.endpoint, os.getpid(), cfg.secure)
    keys = Keys(cfg.run_id)
    loop = asyncio.get_running_loop()
    with Bus(client_config([fleet.endpoint], fleet.role_config("operator")), cfg.run_id, loop) as bus:
        async with asyncio.TaskGroup() as tg:

            def on_proc(_key: str, msg: ProcRequest | ProcDone) -> None:
                if isinstance(msg, ProcRequest):
                    tg.create_task(fleet.on_proc(bus, keys, msg))

            bus.subscribe(keys.proc, proc_codec, on_proc)
            if record:
                rec = await fleet.start_recorder(record)
                await asyncio.wait_for(rec.proc.readline(), READY_S)
            if world is None:
                world = await fleet.start_world(launch_time)
            for name in cfg.remote:
                # The launcher cannot start (or stop) a process on another host: it says how, and the
                # world waits for its hello as for any other creature (the scenario's startup timeout).
                command = fleet.remote_command(name)
                fleet.log.info("remote_creature", creature=name, command=command)
                sys.stderr.write(f"remote {name}: {shlex.join(command)}\n")
                sys.stderr.flush()
            local = [c.name for c in cfg.scenario.creatures if c.name not in cfg.remote]
            await asyncio.gather(*(fleet.start_creature(name, 1) for name in local))
            world_done = tg.create_task(world.proc.wait())
            router = fleet.children[0]  # the world itself in the world bus profile
            router_done = tg.create_task(router.proc.wait())
            stop_wait = tg.create_task(interrupted.wait())
            await asyncio.wait({world_done, router_done, stop_wait}, return_when=asyncio.FIRST_COMPLETED)
            if not world_done.done():
                # Ctrl-C or a dead router: ask the world to finish, then stop everything.
                world.proc.send_signal(signal.SIGTERM)
                with contextlib.suppress(TimeoutError):
                    await asyncio.wait_for(asyncio.shield(world_done), STOP_GRACE_S)
            for t in (world_done, router_done, stop_wait):
                t.cancel()
    await fleet.stop_all(STOP_GRACE_S if not interrupted.is_set() else 0.5)


async def launch(cfg: RunConfig) -> RunSummary:
    """Run one fleet to its end and return the run's summary (world summary plus processes)."""
    launch_time = time.monotonic()
    workdir = Path(cfg.workdir) if cfg.workdir else Path(tempfile.mkdtemp(prefix="coop-run-"))
    workdir.mkdir(parents=True, exist_ok=True)
    loop = asyncio.get_running_loop()
    interrupted = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, interrupted.set)
    summary: RunSummary | None = None
    children: list[Child] = []
    # Children inherit the fork server's environment, so its Zenoh runtime is theirs.
    env = {"ZENOH_RUNTIME": os.environ.get("ZENOH_RUNTIME") or ZENOH_RUNTIME}
    record = cfg.trace or (str(workdir / AUDIT_RECORD) if cfg.audit else None)
    try:
        try:
            async with open_spawner(cfg.spawn, cfg.run_id, str(workdir / "fork-server.log"), env) as spawner:
                fleet = Fleet(cfg, workdir, spawner)
                children = fleet.children
                try:
                    await _run_fleet(fleet, launch_time, interrupted, record)
                    if fleet.summary_path.exists():
                        summary = read_summary(str(fleet.summary_path))
                finally:
                    unregister_run(cfg.run_id)
                    await fleet.stop_all(0.0)
        finally:
            for sig in (signal.SIGINT, signal.SIGTERM):
                loop.remove_signal_handler(sig)
        if summary is not None and record and os.path.exists(record):
            summary = _audit(summary, record, wall_clock=cfg.realtime_hz > 0)
    finally:
        if record and not cfg.trace:
            with contextlib.suppress(FileNotFoundError):
                os.remove(record)
        if not cfg.keep_workdir and not cfg.workdir:
            shutil.rmtree(workdir, ignore_errors=True)
    if summary is None:
        summary = RunSummary(run_id=cfg.run_id, seed=cfg.seed, scenario=cfg.scenario.name, outcome="error")
    return msgspec.structs.replace(
        summary,
        outcome="interrupted" if interrupted.is_set() else summary.outcome,
        processes=[ProcessInfo(c.name, c.role, c.pid, c.exit_code) for c in children],
        reproduce=reproduce_command(cfg),
        trace=os.path.abspath(cfg.trace) if cfg.trace else None,
    )


def _audit(summary: RunSummary, trace: str, wall_clock: bool) -> RunSummary:
    """The summary with the ground-truth checkers' results, read from the run's trace."""
    from coop_actors.audit import audited
    from coop_actors.audit.from_trace import transcript_of

    try:
        return audited(summary, transcript_of(trace, wall_clock))
    except CoopError as exc:
        log.warning("audit_skipped", run=summary.run_id, trace=trace, error=str(exc))
        return summary
