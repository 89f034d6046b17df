"""The world's tick loop, once for both engines: faults and commands, the tick out, the barrier, the step.

It drives a ``WorldCore`` through a ``LockstepPort`` (how ticks leave and process faults are
carried out) on an injected ``Clock`` (how long the barrier waits). The fleet's world service
gives it the bus and the machine's clock; the in-process engine a port that runs every creature
loop the moment a tick is published; tests a fake clock that jumps instead of sleeping.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal, Protocol

import structlog

from protocol.messages import Command, Observation, Tick, WorldFrame
from protocol.summary import Outcome
from protocol.transport.clock import Clock, Waker
from world_service.lockstep import WORLD, WorldCore

__all__ = ["RESEND_S", "LockstepPort", "Pacing", "Stop", "run_lockstep", "until"]

log = structlog.get_logger("coop.world")

RESEND_S = 0.1  # repeat a tick (and their observations) to creatures that have not acted after this long


class LockstepPort(Protocol):
    """What the tick loop needs of the world around it."""

    def publish_tick(self, tick: Tick, obs: Mapping[str, Observation]) -> None:
        """Send the tick to every creature once, and each observation to its creature alone.

        `obs` names the targets: every creature on the roster at first, only those still waited
        for on a resend (the others hear the tick again and ignore it: they have acted on it).
        """

    def publish_frame(self, frame: WorldFrame) -> None:
        """Hand the tick's frame to whoever records the run."""

    async def proc(self, action: Literal["kill", "restart"], creature: str, inc: int) -> None:
        """Carry out a process fault and return once it is done (or could not be confirmed)."""

    def expect_acts(self, remaining: Callable[[], int]) -> int:
        """Take the acts that came; returns how many are still awaited (and wakes the loop only for the last)."""

    def acts_settled(self) -> None:
        """The barrier is over: anything that arrives now wakes the loop again."""


@dataclass(slots=True)
class Stop:
    """Set from outside (a signal) to end the run after the current wait; wakes the loop."""

    wake: Waker = field(default_factory=Waker)
    requested: bool = False

    def set(self) -> None:
        self.requested = True
        self.wake.set()


@dataclass(frozen=True, slots=True)
class Pacing:
    """How ticks follow each other: lockstep with a deadline, or a fixed wall-clock rate."""

    deadline_s: float
    startup_timeout_s: float
    realtime_hz: float = 0.0


PAUSE_POLL_S = 60.0  # a paused world wakes on every command; this only bounds a wait nothing ends


async def until(done: Callable[[], bool], timeout: float, clock: Clock, stop: Stop) -> bool:
    """Wait on stop's waker until done() or timeout seconds of clock have passed; returns done()."""
    deadline = clock.now() + timeout
    while not done():
        left = deadline - clock.now()
        if left <= 0 or stop.requested:
            return done()
        await clock.wait(stop.wake, left)
    return True


async def run_lockstep(
    core: WorldCore,
    port: LockstepPort,
    clock: Clock,
    pacing: Pacing,
    stop: Stop,
    on_phase: Callable[[str, int], None] | None = None,
) -> tuple[Outcome, float]:
    """Run ticks until every task ended, max_ticks, or stop; returns the outcome and the first tick's time."""
    first_tick_at = 0.0
    paused = 0.0  # seconds the operator held the run
    mark = on_phase or (lambda _phase, _tick: None)
    period = 1.0 / pacing.realtime_hz if pacing.realtime_hz > 0 else 0.0
    outcome: Outcome = "max_ticks"
    owed = False  # a stepped tick's frame is still to be published
    while core.tick < core.sc.max_ticks and not stop.requested:
        if core.paused:
            if owed:
                port.publish_frame(core.frame_of_step())
                owed = False
            began = clock.now()
            await until(lambda: not core.paused, PAUSE_POLL_S, clock, stop)
            paused += clock.now() - began  # a wall-clock schedule goes on from where it stopped
            continue
        t = core.open_tick()
        mark("start", t)
        await _process_faults(core, port, clock, pacing, stop, t)
        cmds, refused = core.take_commands(t)
        for exc in refused:
            log.warning("intervention_refused", run=core.run_id, creature=WORLD, error=str(exc), tick=t)
        if core.procs:
            await _live_procs(core, port, clock, pacing, stop, t)
        port.publish_tick(*core.tick_message(t, cmds, core.roster()))
        mark("published", t)
        if owed:
            # The last tick's frame (its safety checks, digest and trace) is done while the creatures work
            # on this one: none of it feeds the tick just published.
            port.publish_frame(core.frame_of_step())
            owed = False
        if t == 1:
            first_tick_at = clock.now()
        if period:
            # A fixed schedule, not a fixed sleep: step time does not stretch the period. Behind it, the loop
            # still yields once, so the acts that came are taken: a world that fell behind heard none of them.
            left = first_tick_at + paused + t * period - clock.now()
            await (until(lambda: False, left, clock, stop) if left > 0 else clock.wait(stop.wake, 0.0))
        else:
            await _barrier(core, port, clock, pacing, stop, t, cmds)
        mark("acted", t)
        core.step_tick(t)
        owed = True
        if core.finished:
            outcome = "done"
            break
    if owed:
        port.publish_frame(core.frame_of_step())
    if stop.requested:
        outcome = "interrupted"
    return outcome, first_tick_at


async def _barrier(
    core: WorldCore,
    port: LockstepPort,
    clock: Clock,
    pacing: Pacing,
    stop: Stop,
    t: int,
    cmds: dict[str, list[Command]],
) -> None:
    """Wait until every live creature acted on t, resending the tick to the silent ones, up to the deadline."""

    def all_acted() -> bool:
        return port.expect_acts(lambda: len(core.waiting())) == 0

    tick_start = clock.now()
    while not all_acted():
        waiting = core.waiting()
        left = pacing.deadline_s - (clock.now() - tick_start)
        if left <= 0:
            core.missed(waiting)
            log.warning("tick_missed", run=core.run_id, creature=WORLD, tick=t, waiting=waiting)
            break
        if await until(all_acted, min(RESEND_S, left), clock, stop) or stop.requested:
            break
        port.publish_tick(*core.tick_message(t, cmds, core.waiting()))
    port.acts_settled()


async def _process_faults(
    core: WorldCore, port: LockstepPort, clock: Clock, pacing: Pacing, stop: Stop, t: int
) -> None:
    for k in core.sc.faults.kills:
        if k.tick == t and core.members[k.creature].alive:
            await _kill(core, port, k.creature, t)
        if k.restart == t and not core.members[k.creature].alive:
            await _restart(core, port, clock, pacing, stop, k.creature, t)


async def _live_procs(core: WorldCore, port: LockstepPort, clock: Clock, pacing: Pacing, stop: Stop, t: int) -> None:
    """The operator's kills and restarts of tick t; a restart of a live creature kills it first."""
    procs, core.procs = core.procs, []
    for action, name in procs:
        if core.members[name].alive:
            await _kill(core, port, name, t)
        if action == "restart":
            await _restart(core, port, clock, pacing, stop, name, t)


async def _kill(core: WorldCore, port: LockstepPort, name: str, t: int) -> None:
    core.killing(name)
    await port.proc("kill", name, 0)
    core.killed(name, t)


async def _restart(
    core: WorldCore, port: LockstepPort, clock: Clock, pacing: Pacing, stop: Stop, name: str, t: int
) -> None:
    inc = core.restarting(name)
    await port.proc("restart", name, inc)
    await until(lambda: core.joined(name), pacing.startup_timeout_s, clock, stop)
    core.restarted(name, t)
