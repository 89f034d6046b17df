"""The creature process: one asyncio loop, one Zenoh session, one CreatureLoop.

It waits until it holds the world's tick t (public: the RF manifest and the roster), its own
observation of t (on its own key, which no other creature hears) and every RF message the
tick's manifest names, then runs the loop and publishes RF and its act.
"""

from __future__ import annotations

import asyncio
import functools
import os
import resource
import signal
from dataclasses import dataclass
from typing import Any

import structlog

from coop_actors.behaviours import persona_from_spec
from coop_actors.loop import CreatureLoop
from protocol.codec import obs_codec, rf_codec, tick_codec
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import Bye, FaultDecisions, FaultItem, Hello, Observation, RfMsg, RunEnd, Tick
from protocol.scenario import Scenario
from protocol.transport import Bus, Clock, Handoff, MonotonicClock, PhaseMarks, Waker, client_config

__all__ = ["RF_EVERYWHERE_ENV", "CreatureOptions", "pss_kb", "run_creature"]

log = structlog.get_logger("coop.creature")

HELLO_EVERY_S = 0.1  # until the world's first tick arrives
FAULTS_EVERY = 50  # ticks between fault-trace batches: the trace is not on the lockstep path
WORLD_SILENCE_S = 30.0  # a world gone this long means the run is over for us
RF_IDLE_WAKE_AT = 256  # RF samples that wake an idle creature anyway (keeps its backlog bounded)
OBS_IDLE_WAKE_AT = 256  # the same for observations: each is taken when its tick comes, and that wakes the loop
RF_EVERYWHERE_ENV = "COOP_RF_EVERYWHERE"
"""``1``: with a radio range, the bus still carries every message to every creature, whose injector drops what is
out of range (how fleets ran before, for comparison: the same digests, N times the messages)."""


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
    tls: dict[str, Any] | None = None  # TLS settings on top of the config (`coop join` on another host)


class _Shell:
    def __init__(self, opts: CreatureOptions, scenario: Scenario, bus: Bus, clock: Clock) -> None:
        self.opts = opts
        self.clock = clock
        self.keys = Keys(opts.run_id)
        spec = scenario.creature(opts.name)
        self.persona = persona_from_spec(spec, opts.run_id, opts.inc, opts.seed, scenario.radius, scenario.navigation)
        self.loop = CreatureLoop(self.persona, spec.budget, scenario.faults, opts.seed)
        if os.environ.get(RF_EVERYWHERE_ENV) == "1":
            self.loop.scoped = False  # a baseline: every message to every creature, out of range dropped on arrival
        self.bus = bus
        self.ticks: dict[int, Tick] = {}
        self.obs: dict[int, Observation] = {}
        self.obs_in: Handoff | None = None  # set once the observation subscription exists
        self.ended = False
        self.started = False
        self.waker = Waker()
        self.phases = PhaseMarks(f"{opts.name}.{opts.inc}")
        self._faults: list[FaultItem] = []
        self._cpu_at_start = 0.0  # the process's CPU seconds as its first step begins
        self.log = log.bind(run=opts.run_id, creature=opts.name)

    # A tick and its observation travel on two keys. The world puts the observation first and the
    # tick last from one session, so the observation waits in its hand-off (which wakes nobody)
    # and the tick wakes the loop once, with both in hand. Whatever order they come in, the loop
    # acts on t only when it holds both: a tick whose observation is still to come lets the
    # observation wake the loop.

    def on_tick(self, _key: str, msg: Tick | RunEnd) -> None:
        self.last_heard = self.clock.now()
        if isinstance(msg, RunEnd):
            self.ended = True
            self.waker.set()
            return
        if self.opts.name not in msg.roster:
            return  # not on the roster yet (or any more)
        self.started = True
        t = msg.tick
        if t <= self.loop.last_tick:
            if self.obs_in is not None:
                self.obs_in.flush()  # a resend: an observation of it sent again means our act was missed
            return
        complete = t not in self.ticks and t in self.obs
        self.ticks[t] = msg
        if complete:
            self._in_hand(t)
        else:
            self._arm_obs()  # take the observation that came first; if it is still to come, it wakes the loop

    def on_obs(self, key: str, msg: Observation) -> None:
        self.last_heard = self.clock.now()
        me = self.opts.name
        if msg.to is not None and msg.to != me:
            error = DecodeError("wrong_receiver", f"obs: observation for {msg.to!r} published under key of {me!r}")
            self.bus.rejects.reject("obs", key, error, 0)
            return
        self.started = True
        t = msg.tick
        if t > self.loop.last_tick:
            new = t not in self.obs
            self.obs[t] = msg
            if new and t in self.ticks:
                self._in_hand(t)
        elif t == self.loop.last_tick and self.loop.last_act is not None:
            self.bus.put(self.keys.act(me), self.loop.last_act)  # the world missed our act: repeat it

    def _in_hand(self, t: int) -> None:
        """Tick t and its observation are both here: wake the loop."""
        self.phases.mark("rx", t)
        self.waker.set()

    def _arm_obs(self) -> None:
        """Take the observations that came; the next one wakes the loop only while a tick held waits for it."""
        if self.obs_in is not None and self.obs_in.expect(lambda: 1 if self.ticks and self._next() is None else 0) == 0:
            self.obs_in.wake_at = OBS_IDLE_WAKE_AT

    def _next(self) -> int | None:
        """The tick to act on (the oldest held with its observation; realtime: the newest), or None."""
        held = [t for t in self.ticks if t in self.obs]
        if not held:
            return None
        return max(held) if self.opts.realtime else min(held)

    def _drop_through(self, t: int) -> None:
        """Forget the ticks and observations up to t (acted on, or passed by in a stall)."""
        for old in [k for k in self.ticks if k <= t]:
            del self.ticks[old]
        for old in [k for k in self.obs if k <= t]:
            del self.obs[old]
        self._arm_obs()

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
        self.obs_in = self.bus.subscribe(self.keys.obs(me), obs_codec, self.on_obs)
        self.obs_in.wake_at = OBS_IDLE_WAKE_AT
        self.bus.subscribe(self.keys.tick, tick_codec, self.on_tick)
        if self.loop.scoped:
            # A radio with a range: only the copies addressed to this creature, sent where it could hear them.
            key, sender_of = self.keys.rf_to_me(me), self.keys.sender_in_rf_to
        else:
            key, sender_of = self.keys.rf_all, self.keys.sender_in_rf
        rf_in = self.bus.subscribe(key, rf_codec, self.on_rf, sender_from_key=sender_of)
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
            t = self._next()
            if t is None:
                await self.clock.wait(self.waker, HELLO_EVERY_S if not self.started else 1.0)
                continue
            if self.loop.stalled(t):
                # The loop is stalled (a robot fault): this tick passes it by, and its RF waits to be decided.
                self._drop_through(t)
                continue
            tick, obs = self.ticks[t], self.obs[t]
            # Take the RF that came; if the manifest names more, only the last of it wakes the loop.
            unheard = functools.partial(self.loop.missing, tick, obs)
            missing = rf_in.expect(unheard)
            if missing:
                deadline = self.clock.now() + self.opts.rf_wait_s
                while missing and self.clock.now() < deadline and not self.ended:
                    await self.clock.wait(self.waker, deadline - self.clock.now())
                    missing = rf_in.expect(unheard)
                if missing:
                    self.log.warning("rf_missing", tick=t, missing=missing, unheard=self.loop.unheard(tick, obs))
            rf_in.wake_at = RF_IDLE_WAKE_AT
            self._drop_through(t)
            self.loop.c.rejected = self.bus.rejects.total
            self.loop.c.queue_overflow = self.bus.handoff_overflow
            if not self._cpu_at_start:
                self._cpu_at_start = _cpu_s()
            out = self.loop.step(tick, obs, missing)
            if out.late is not None:
                self.bus.put(self.keys.act(me), out.late)  # what a stall held: the world takes it as late
            # RF may be batched (not express): nobody acts on it before the next tick, whose express
            # put flushes it on the router's links; batched, it costs receivers a third of the CPU.
            for kind, data in out.rf:
                self.bus.put_bytes(self.keys.rf(me, kind), data, express=False)  # with a range: the recorder's
                for receiver in out.to:
                    self.bus.put_bytes(self.keys.rf_to(receiver, me, kind), data, express=False)
            if not out.hold:
                self.bus.put(self.keys.act(me), out.act)
            self.phases.mark("act", t)
            if out.faults is not None:
                self._faults.extend(out.faults.items)
            if len(self._faults) >= 256 or t % FAULTS_EVERY == 0:
                self._flush_faults(t)
        ticked_until = _cpu_s()  # the run has ended for it: what follows is the leaving
        self._flush_faults(self.loop.last_tick)
        usage = resource.getrusage(resource.RUSAGE_SELF)
        bye = Bye(
            run=self.opts.run_id,
            sender=me,
            inc=self.opts.inc,
            seq=0,
            tick=self.loop.last_tick,
            counters=self.loop.counters(),
            peak_rss_kb=usage.ru_maxrss,
            cpu_ms=min(2**32 - 1, round((usage.ru_utime + usage.ru_stime) * 1000)),
            pss_kb=min(2**32 - 1, pss_kb()),
            ticking_cpu_ms=min(2**32 - 1, round(max(0.0, ticked_until - self._cpu_at_start) * 1000))
            if self._cpu_at_start
            else 0,
        )
        self.bus.put(self.keys.act(me), bye)
        self.phases.dump()
        self.log.info("creature_stopped", tick=self.loop.last_tick)


def _cpu_s() -> float:
    """This process's CPU time so far, user and system, every thread (Zenoh's own included)."""
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def pss_kb(path: str = "/proc/self/smaps_rollup") -> int:
    """This process's proportional set size in KiB; 0 where the kernel does not say (not Linux)."""
    try:
        with open(path, "rb") as f:
            for line in f:
                if line.startswith(b"Pss:"):
                    return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return 0


async def run_creature(opts: CreatureOptions, scenario: Scenario) -> None:
    """Run one creature until the world ends the run or the process is told to stop."""
    loop = asyncio.get_running_loop()
    with Bus(client_config(opts.connect, opts.config_file, peer=opts.peer, tls=opts.tls), opts.run_id, loop) as bus:
        shell = _Shell(opts, scenario, bus, MonotonicClock())

        def stop() -> None:
            shell.ended = True
            shell.waker.set()

        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop)
        async with asyncio.TaskGroup() as tg:
            tg.create_task(shell.run())
