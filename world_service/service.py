"""The world service process: the lockstep core and its tick loop over the bus.

The bus feeds the core what arrives (hellos, acts, byes, presence, operator commands); the
tick loop (``world_service.driver``) publishes ticks through it (the tick on the key every
creature hears, each observation on its own creature's key) and waits on the machine's clock;
process faults go to the launcher as requests on ``ctl/proc`` and are awaited.
"""

from __future__ import annotations

import asyncio
import signal
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import msgspec
import structlog
import zenoh

from protocol.codec import act_codec, cmd_codec, encode, proc_codec
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import (
    Act,
    Bye,
    CmdReply,
    Hello,
    Observation,
    ProcDone,
    ProcRequest,
    Tick,
    WorldFrame,
)
from protocol.runinfo import RunInfo
from protocol.scenario import Scenario
from protocol.summary import Outcome, RunSummary, Timing
from protocol.transport import READY, Bus, Clock, Handoff, MonotonicClock, PhaseMarks, client_config, router_config
from world_service.driver import Pacing, Stop, run_lockstep, until
from world_service.interventions import InterventionError
from world_service.lockstep import WORLD, WorldCore

__all__ = ["WorldOptions", "WorldShell", "read_summary", "run_world"]

log = structlog.get_logger("coop.world")

BYE_WAIT_S = 5.0  # only waited out when creatures are slow to say bye
PROC_WAIT_S = 10.0  # the launcher confirms a kill or restart in milliseconds; this is for a lost one


@dataclass(frozen=True, slots=True)
class WorldOptions:
    """How the world service is started."""

    run_id: str
    seed: int
    connect: list[str]
    summary_path: str
    config_file: str | None = None
    launch_time: float = 0.0  # the launcher's time.monotonic() at launch (one clock for a host's processes)
    realtime_hz: float = 0.0
    peer: bool = False  # a peer session (the peer bus profile) instead of a client of the router
    listen: tuple[str, ...] = ()  # the world's own session is the run's router, listening here (the world bus profile)
    recorded: bool = False  # a recorder is part of the run: publish every frame, not only when a listener shows


class WorldShell:
    """The bus side of the world: inputs into the core, ticks and process faults out."""

    def __init__(self, opts: WorldOptions, core: WorldCore, bus: Bus, clock: Clock) -> None:
        self.opts = opts
        self.core = core
        self.bus = bus
        self.clock = clock
        self.keys = Keys(opts.run_id)
        self.stop = Stop()
        self.proc_done: dict[tuple[str, str], ProcDone] = {}
        self.act_in: Handoff | None = None  # set once the act subscription exists
        self.log = log.bind(run=opts.run_id, creature=WORLD)

    # ------------------------------------------------------------------ inputs (on the loop)

    def on_act(self, key: str, msg: Hello | Act | Bye) -> None:
        if msg.sender not in self.core.members:
            error = DecodeError("unknown_creature", f"act: no creature named {msg.sender!r}")
            self.bus.rejects.reject("act", key, error, 0)
            return
        if isinstance(msg, Hello):
            if self.core.on_hello(msg):
                self.log.info("creature_joined", creature=msg.sender, inc=msg.inc, pid=msg.pid)
        elif isinstance(msg, Act):
            self.core.on_act(msg)
        else:
            self.core.on_bye(msg)
        self.stop.wake.set()

    def on_liveliness(self, key: str, alive: bool) -> None:
        name = self.keys.name_in(key)
        if not alive and self.core.on_gone(name):
            self.log.warning(
                "creature_gone", creature=name, tick=self.core.tick, scheduled=self.core.members[name].killing
            )
        self.stop.wake.set()

    def on_proc(self, _key: str, msg: ProcRequest | ProcDone) -> None:
        if isinstance(msg, ProcDone):
            self.proc_done[(msg.action, msg.creature)] = msg
            self.stop.wake.set()

    def on_query(self, query: zenoh.Query) -> None:
        with query:
            payload = query.payload
            data = payload.to_bytes() if payload is not None else b""
            try:
                cmd = cmd_codec.decode(data, self.opts.run_id)
                self.core.validate(cmd)
            except (DecodeError, InterventionError) as exc:
                if isinstance(exc, DecodeError):
                    self.bus.rejects.reject("cmd", str(query.key_expr), exc, len(data))
                query.reply(query.key_expr, encode(CmdReply(ok=False, tick=self.core.tick, error=str(exc))))
                return
            self.core.accept(cmd)
            self.stop.wake.set()  # a paused loop waits for Continue
            query.reply(query.key_expr, encode(CmdReply(ok=True, tick=self.core.tick + 1)))

    def on_run_info(self, query: zenoh.Query) -> None:
        # A creature started on another host (`coop join`) learns the run from here: no file is copied.
        info = RunInfo(self.opts.run_id, self.opts.seed, self.core.sc, realtime=self.opts.realtime_hz > 0)
        with query:
            query.reply(self.keys.run_info, encode(info))

    # ------------------------------------------------------------------ the port the tick loop drives

    def publish_tick(self, tick: Tick, obs: Mapping[str, Observation]) -> None:
        # The observations first, the tick last, from one session at one priority, so Zenoh delivers them
        # in this order: a creature's observation waits in its hand-off (which does not wake it) until
        # the tick, which every creature waits for, wakes it once with both in hand. The observations are
        # not express: the tick's express put flushes them with it, and a 5-creature tick is then published
        # in 200-270 us instead of 375-560 us (one express put: 150-200 us; a loaded 2-core machine).
        for name, o in obs.items():
            self.bus.put(self.keys.obs(name), o, express=False)
        self.bus.put(self.keys.tick, tick)

    def publish_frame(self, frame: WorldFrame) -> None:
        # Zenoh's matching status can lag a subscription by a tick: a run with a recorder never asks it.
        if self.opts.recorded or self.bus.has_subscribers(self.keys.trace_world):
            self.bus.put(self.keys.trace_world, frame)

    async def proc(self, action: Literal["kill", "restart"], creature: str, inc: int) -> None:
        self.proc_done.pop((action, creature), None)
        env = self.core.envelope()
        self.bus.put(self.keys.proc, ProcRequest(**env, action=action, creature=creature, new_inc=inc))
        if not await until(lambda: (action, creature) in self.proc_done, PROC_WAIT_S, self.clock, self.stop):
            self.log.error("proc_fault_unconfirmed", action=action, target=creature)

    def expect_acts(self, remaining: Callable[[], int]) -> int:
        return remaining() if self.act_in is None else self.act_in.expect(remaining)

    def acts_settled(self) -> None:
        if self.act_in is not None:
            self.act_in.wake_at = 1  # hellos, byes and late acts wake the loop again

    # ------------------------------------------------------------------ the run

    async def run(self) -> Outcome:
        sc = self.core.sc
        phases = PhaseMarks(WORLD)
        outcome: Outcome = "startup_failed"
        first_tick_at = 0.0
        if await until(self.core.all_joined, sc.timing.startup_timeout_s, self.clock, self.stop):
            pacing = Pacing(sc.timing.tick_deadline_ms / 1000.0, sc.timing.startup_timeout_s, self.opts.realtime_hz)
            outcome, first_tick_at = await run_lockstep(self.core, self, self.clock, pacing, self.stop, phases.mark)
        else:
            missing = [n for n, m in self.core.members.items() if not m.joined]
            self.log.error("startup_incomplete", missing=missing)
        await self.finish(outcome, first_tick_at)
        phases.dump()
        return outcome

    async def finish(self, outcome: Outcome, first_tick_at: float) -> None:
        # A creature's token and its bye travel on two keys, in no order: wait for the byes themselves, or a
        # token gone first would end the wait before the last counters, RSS and CPU time are in.
        owed = {f"{n}.{m.inc}" for n, m in self.core.members.items() if m.joined}
        verdicts, run_end = self.core.end(outcome)
        self.bus.put(self.keys.trace_world, verdicts)
        self.bus.put(self.keys.tick, run_end)
        self.stop.requested = False  # the byes are still worth waiting for after a stop
        await until(lambda: owed <= self.core.byes.keys(), BYE_WAIT_S, self.clock, self.stop)
        summary = self.core.summary(outcome, self.timing(first_tick_at), self.bus.rejects.total)
        Path(self.opts.summary_path).write_bytes(msgspec.json.encode(summary))

    def timing(self, first_tick_at: float) -> Timing:
        ticks = self.core.state.tick
        run_s = self.clock.now() - first_tick_at if first_tick_at else 0.0
        launched = self.opts.launch_time
        return Timing(
            startup_s=round(first_tick_at - launched, 4) if launched and first_tick_at else None,
            ticks_per_s=round(ticks / run_s, 1) if run_s > 0 else None,
            run_s=round(run_s, 4),
        )


def read_summary(path: str) -> RunSummary:
    """A summary the world service wrote."""
    return msgspec.json.decode(Path(path).read_bytes(), type=RunSummary)


async def run_world(opts: WorldOptions, scenario: Scenario) -> Outcome:
    """Run the world service until the run ends; returns the outcome."""
    loop = asyncio.get_running_loop()
    if opts.listen:
        conf = router_config(list(opts.listen), opts.config_file)
    else:
        conf = client_config(opts.connect, opts.config_file, peer=opts.peer)
    with Bus(conf, opts.run_id, loop) as bus:
        if opts.listen:
            # The launcher starts the rest of the run once the world says it listens (as a router says).
            sys.stdout.write(f"{READY.decode()} {' '.join(opts.listen)}\n")
            sys.stdout.flush()
        core = WorldCore(scenario, opts.seed, opts.run_id)
        core.ledger.late_ok = opts.realtime_hz > 0
        shell = WorldShell(opts, core, bus, MonotonicClock())
        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, shell.stop.set)
        keys = shell.keys
        shell.act_in = bus.subscribe(keys.act_all, act_codec, shell.on_act, sender_from_key=keys.name_in)
        bus.subscribe(keys.proc, proc_codec, shell.on_proc)
        bus.watch_liveliness(keys.alive_all, shell.on_liveliness)
        bus.declare_queryable(keys.cmd, shell.on_query)
        bus.declare_queryable(keys.run_info, shell.on_run_info)
        bus.declare_token(keys.alive(WORLD))
        async with asyncio.TaskGroup() as tg:
            outcome = await tg.create_task(shell.run())
        shell.log.info("world_stopped", outcome=outcome, ticks=shell.core.state.tick)
        return outcome
