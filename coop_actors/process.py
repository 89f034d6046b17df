"""The creature process: one asyncio loop, one Zenoh session, one CreatureLoop.

It waits until it holds the world's tick (which carries its observation) and every RF
message the tick's manifest names, then runs the loop and publishes RF and its act.
"""

from __future__ import annotations

import asyncio
import functools
import os
import resource
import signal
from dataclasses import dataclass

import structlog

from coop_actors.behaviours import persona_from_spec
from coop_actors.loop import CreatureLoop
from protocol.codec import observation_in, rf_codec, tick_codec
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import Bye, FaultDecisions, FaultItem, Hello, RfMsg, RunEnd, Tick
from protocol.scenario import Scenario
from protocol.transport import Bus, Clock, MonotonicClock, PhaseMarks, Waker, client_config

__all__ = ["CreatureOptions", "run_creature"]

log = structlog.get_logger("coop.creature")

HELLO_EVERY_S = 0.1  # until the world's first tick arrives
FAULTS_EVERY = 50  # ticks between fault-trace batches: the trace is not on the lockstep path
WORLD_SILENCE_S = 30.0  # a world gone this long means the run is over for us
RF_IDLE_WAKE_AT = 256  # RF samples that wake an idle creature anyway (keeps its backlog bounded)


@dataclass(frozen=True, slots=True)
class CreatureOptions:
    """How one creature process is started."""

    run_id: str
    name: str
    inc: int
    seed: int
    connect: list[str]
    config_file: str | None = None
    rf_wait_s: float = 0.5  # how long to wait for messages a manifest names before giving up on them
    realtime: bool = False
    peer: bool = False  # a peer session (the peer bus profile) instead of a client of the router


class _Shell:
    def __init__(self, opts: CreatureOptions, scenario: Scenario, bus: Bus, clock: Clock) -> None:
        self.opts = opts
        self.clock = clock
        self.keys = Keys(opts.run_id)
        spec = scenario.creature(opts.name)
        self.persona = persona_from_spec(spec, opts.run_id, opts.inc, opts.seed)
        self.loop = CreatureLoop(self.persona, spec.budget, scenario.faults, opts.seed)
        self.bus = bus
        self.ticks: dict[int, Tick] = {}
        self.ended = False
        self.started = False
        self.waker = Waker()
        self.phases = PhaseMarks(f"{opts.name}.{opts.inc}")
        self._faults: list[FaultItem] = []
        self.log = log.bind(run=opts.run_id, creature=opts.name)

    def on_tick(self, _key: str, msg: Tick | RunEnd) -> None:
        self.last_heard = self.clock.now()
        if isinstance(msg, RunEnd):
            self.ended = True
        elif self.opts.name not in msg.obs:
            return  # not on the roster yet (or any more)
        elif msg.tick > self.loop.last_tick:
            self.phases.mark("rx", msg.tick)
            self.ticks[msg.tick] = msg
        elif msg.tick == self.loop.last_tick and self.loop.last_act is not None:
            self.bus.put(self.keys.act(self.opts.name), self.loop.last_act)  # the world missed our act: repeat it
        self.started = True
        self.waker.set()

    def on_rf(self, _key: str, msg: RfMsg) -> None:
        self.loop.receive(msg)
        self.waker.set()

    def _flush_faults(self, tick: int) -> None:
        if self._faults:
            p = self.persona
            batch = FaultDecisions(
                run=p.run, sender=p.name, inc=p.inc, seq=tick, tick=tick, receiver=p.name, items=self._faults
            )
            self.bus.put(self.keys.trace_faults(p.name), batch, express=False)
            self._faults = []

    async def run(self) -> None:
        me = self.opts.name
        self.last_heard = self.clock.now()
        self.bus.subscribe(self.keys.tick, tick_codec, self.on_tick)
        rf_in = self.bus.subscribe(self.keys.rf_all, rf_codec, self.on_rf, sender_from_key=self.keys.sender_in_rf)
        # RF alone never wakes this loop: it is taken when a tick is, and waited for only when a
        # tick's manifest names messages not here yet. At 50 creatures that saves most wake-ups.
        rf_in.wake_at = RF_IDLE_WAKE_AT
        self.bus.declare_token(self.keys.alive(me))
        hello = Hello(
            run=self.opts.run_id, sender=me, inc=self.opts.inc, seq=0, tick=0, kind=self.persona.kind, pid=os.getpid()
        )
        next_hello = 0.0
        while not self.ended:
            now = self.clock.now()
            if not self.started and now >= next_hello:
                self.bus.put(self.keys.act(me), hello)
                next_hello = now + HELLO_EVERY_S
            if now - self.last_heard > WORLD_SILENCE_S:
                self.log.error("world_silent", seconds=WORLD_SILENCE_S)
                break
            if not self.ticks:
                await self.clock.wait(self.waker, HELLO_EVERY_S if not self.started else 1.0)
                continue
            # Lockstep acts on the oldest tick it holds; realtime skips to the newest.
            t = max(self.ticks) if self.opts.realtime else min(self.ticks)
            tick = self.ticks[t]
            # Take the RF that came; if the manifest names more, only the last of it wakes the loop.
            unheard = functools.partial(self.loop.missing, tick)
            missing = rf_in.expect(unheard)
            if missing:
                deadline = self.clock.now() + self.opts.rf_wait_s
                while missing and self.clock.now() < deadline and not self.ended:
                    await self.clock.wait(self.waker, deadline - self.clock.now())
                    missing = rf_in.expect(unheard)
                if missing:
                    self.log.warning("rf_missing", tick=t, missing=missing)
            rf_in.wake_at = RF_IDLE_WAKE_AT
            for old in [k for k in self.ticks if k <= t]:
                del self.ticks[old]
            self.loop.c.rejected = self.bus.rejects.total
            self.loop.c.queue_overflow = self.bus.handoff_overflow
            try:
                obs = observation_in(tick, me)
            except DecodeError as exc:
                self.bus.rejects.reject("tick", self.keys.tick, exc, 0)
                continue
            out = self.loop.step(tick, obs, missing)
            # RF may be batched (not express): nobody acts on it before the next tick, whose express
            # put flushes it on the router's links; batched, it costs receivers a third of the CPU.
            for kind, data in out.rf:
                self.bus.put_bytes(self.keys.rf(me, kind), data, express=False)
            self.bus.put(self.keys.act(me), out.act)
            self.phases.mark("act", t)
            if out.faults is not None:
                self._faults.extend(out.faults.items)
            if len(self._faults) >= 256 or t % FAULTS_EVERY == 0:
                self._flush_faults(t)
        self._flush_faults(self.loop.last_tick)
        rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        bye = Bye(
            run=self.opts.run_id,
            sender=me,
            inc=self.opts.inc,
            seq=0,
            tick=self.loop.last_tick,
            counters=self.loop.counters(),
            peak_rss_kb=rss,
        )
        self.bus.put(self.keys.act(me), bye)
        self.phases.dump()
        self.log.info("creature_stopped", tick=self.loop.last_tick)


async def run_creature(opts: CreatureOptions, scenario: Scenario) -> None:
    """Run one creature until the world ends the run or the process is told to stop."""
    loop = asyncio.get_running_loop()
    with Bus(client_config(opts.connect, opts.config_file, peer=opts.peer), opts.run_id, loop) as bus:
        shell = _Shell(opts, scenario, bus, MonotonicClock())

        def stop() -> None:
            shell.ended = True
            shell.waker.set()

        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop)
        async with asyncio.TaskGroup() as tg:
            tg.create_task(shell.run())
