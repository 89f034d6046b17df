"""One run in this process: the fleet's lockstep core and tick loop, with every creature's own loop and no bus.

The tick loop is the world service's (``world_service.driver``); only the port differs. Publishing
tick t runs each creature's budgeted loop on it, and every RF message sent at t is heard by all
before t + 1 (the manifest guarantees that in a fleet). Same seed, same digest as ``coop run``
(an integration test holds it to that); it exists so that experiments of hundreds of runs
(``coop faults beacons``) take minutes. Process faults need the launcher, so a plan with kills is refused.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Literal

import msgspec

from coop_actors.behaviours import persona_from_spec
from coop_actors.loop import CreatureLoop
from protocol.codec import observation_in, rf_codec
from protocol.errors import CoopError
from protocol.messages import Hello, RfMsg, Tick, WorldFrame
from protocol.scenario import Scenario
from protocol.summary import RunSummary, Timing
from protocol.transport.clock import Waker
from world_service.driver import Pacing, Stop, run_lockstep
from world_service.lockstep import WorldCore

__all__ = ["run_inproc"]

RUN_ID = "inproc"


class _NoWait:
    """The clock of a run whose every act is in hand the moment its tick is published: nothing waits on it."""

    def now(self) -> float:
        return time.monotonic()

    async def wait(self, waker: Waker, timeout: float) -> None:
        raise AssertionError("an in-process tick never waits")


class _Loops:
    """The port: a published tick runs every creature it names; their RF is heard by all."""

    def __init__(self, core: WorldCore, loops: dict[str, CreatureLoop]) -> None:
        self.core = core
        self.loops = loops

    def publish_tick(self, tick: Tick) -> None:
        heard: list[RfMsg] = []
        for name in tick.roster:
            out = self.loops[name].step(tick, observation_in(tick, name), 0)
            heard.extend(rf_codec.decode(data, RUN_ID) for _, data in out.rf)
            self.core.on_act(out.act)
        for msg in heard:
            for loop in self.loops.values():
                loop.receive(msg)

    def publish_frame(self, frame: WorldFrame) -> None:
        pass

    async def proc(self, action: Literal["kill", "restart"], creature: str, inc: int) -> None:
        raise AssertionError("kills are refused before an in-process run starts")

    def expect_acts(self, remaining: Callable[[], int]) -> int:
        return remaining()

    def acts_settled(self) -> None:
        pass


def run_inproc(sc: Scenario, seed: int) -> RunSummary:
    """Run scenario sc with seed to its end in this process; returns the world's summary."""
    if sc.faults.kills:
        raise CoopError("an in-process run cannot kill processes: use a fleet (coop run) for kills")
    core = WorldCore(sc, seed, RUN_ID)
    loops = {
        c.name: CreatureLoop(persona_from_spec(c, RUN_ID, 1, seed), c.budget, sc.faults, seed) for c in sc.creatures
    }
    for c in sc.creatures:
        core.on_hello(Hello(run=RUN_ID, sender=c.name, inc=1, seq=0, tick=0, kind=c.kind, pid=0))
    clock = _NoWait()
    pacing = Pacing(sc.timing.tick_deadline_ms / 1000.0, sc.timing.startup_timeout_s)
    started = clock.now()
    outcome, _ = asyncio.run(run_lockstep(core, _Loops(core, loops), clock, pacing, Stop()))
    run_s = clock.now() - started
    timing = Timing(ticks_per_s=round(core.state.tick / run_s, 1) if run_s > 0 else None, run_s=round(run_s, 4))
    summary = core.summary(outcome, timing, rejected=0)
    return msgspec.structs.replace(summary, engine="inproc")
