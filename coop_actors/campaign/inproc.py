"""One run in this process: the fleet's lockstep core and tick loop, with every creature's own loop and no bus.

The tick loop is the world service's (``world_service.driver``); only the port differs. Publishing
tick t runs each creature's budgeted loop on it, and every RF message sent at t is heard by all
before t + 1 (the manifest guarantees that in a fleet). Same seed, same digest as ``coop run``
(an integration test holds it to that); it exists so that experiments of hundreds of runs
(``coop faults beacons``) take minutes. Kills and restarts drop and renew a creature's loop.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable, Mapping
from typing import Literal

import msgspec

from coop_actors.audit import audited
from coop_actors.audit.transcript import Decision, Transcript
from coop_actors.behaviours import persona_from_spec
from coop_actors.loop import CreatureLoop
from protocol.codec import rf_codec
from protocol.messages import Hello, Observation, RfMsg, Tick, WorldFrame
from protocol.scenario import Scenario
from protocol.summary import RunSummary, Timing
from protocol.transport.clock import Waker
from world_service.driver import Pacing, Stop, run_lockstep
from world_service.lockstep import WorldCore

__all__ = ["drive", "greeted_core", "run_inproc"]

RUN_ID = "inproc"


class _NoWait:
    """The clock of a run whose every act is in hand the moment its tick is published.

    Nothing should wait on it; if something does (a creature that did not act), time jumps to the
    deadline at once, so the miss is counted as in a fleet instead of the run hanging.
    """

    def __init__(self) -> None:
        self._ahead = 0.0

    def now(self) -> float:
        return time.monotonic() + self._ahead

    async def wait(self, waker: Waker, timeout: float) -> None:
        self._ahead += max(0.0, timeout)


class _Loops:
    """The port: a published tick runs every creature it has an observation for, on its own; their RF is heard by all.

    A kill drops a creature's loop (what it sent is still heard, what was sent to it is lost, as in a
    fleet); a restart gives it a fresh loop of the new incarnation, which says hello at once.
    """

    def __init__(self, core: WorldCore, seed: int, transcript: Transcript) -> None:
        self.core = core
        self.seed = seed
        sc = core.sc
        self.loops = {c.name: self._loop(c.name, 1) for c in sc.creatures}
        self.tr = transcript

    def _loop(self, name: str, inc: int) -> CreatureLoop:
        c = self.core.sc.creature(name)
        sc = self.core.sc
        return CreatureLoop(
            persona_from_spec(c, RUN_ID, inc, self.seed, sc.radius, sc.navigation), c.budget, sc.faults, self.seed
        )

    def publish_tick(self, tick: Tick, obs: Mapping[str, Observation]) -> None:
        heard: list[tuple[RfMsg, tuple[str, ...]]] = []
        tr = self.tr
        tr.rosters.setdefault(tick.tick, list(tick.roster))
        for name, o in obs.items():
            creature = self.loops[name]
            tr.obs[(name, tick.tick)] = o
            if creature.stalled(tick.tick):
                continue  # a stalled loop (a robot fault) lets the tick pass; the world does not wait for it
            out = creature.step(tick, o, creature.missing(tick, o))  # 0 unless the manifest names what was never sent
            sent = [rf_codec.decode(data, RUN_ID) for _, data in out.rf]
            heard.extend((msg, out.to) for msg in sent)
            for act in (out.late, None if out.hold else out.act):
                if act is not None:
                    self.core.on_act(act)  # a late one first, as a fleet's shell publishes it
                    tr.add_act(act)
            tr.rf.extend(sent)
            if out.faults is not None:
                tr.decisions.extend(Decision(name, out.act.inc, item) for item in out.faults.items)
        self._hear(heard)

    def _hear(self, heard: list[tuple[RfMsg, tuple[str, ...]]]) -> None:
        """Every live loop hears the tick's RF; with a radio range only those in range, as on a fleet's bus."""
        ranged = self.core.sc.faults.radio.on
        for msg, to in heard:
            for name in to if ranged else list(self.loops):
                loop = self.loops.get(name)
                if loop is not None:
                    loop.receive(msg)

    def publish_frame(self, frame: WorldFrame) -> None:
        self.tr.frames[frame.tick] = frame

    async def proc(self, action: Literal["kill", "restart"], creature: str, inc: int) -> None:
        if action == "kill":
            del self.loops[creature]
            return
        self.loops[creature] = self._loop(creature, inc)
        kind = self.core.sc.creature(creature).kind
        self.core.on_hello(Hello(run=RUN_ID, sender=creature, inc=inc, seq=0, tick=0, kind=kind, pid=0))
        self.tr.restarts[(creature, inc)] = self.core.tick

    def expect_acts(self, remaining: Callable[[], int]) -> int:
        return remaining()

    def acts_settled(self) -> None:
        pass


def greeted_core(sc: Scenario, seed: int) -> WorldCore:
    """A world core whose every creature has said hello, as the in-process engine starts one."""
    core = WorldCore(sc, seed, RUN_ID)
    for c in sc.creatures:
        core.on_hello(Hello(run=RUN_ID, sender=c.name, inc=1, seq=0, tick=0, kind=c.kind, pid=0))
    return core


def drive(core: WorldCore, port: _Loops, realtime_hz: float = 0.0) -> RunSummary:
    """Run the tick loop on a clock that never waits, end the run (the world's own RF ledger) and summarise it."""
    sc = core.sc
    clock = _NoWait()
    pacing = Pacing(sc.timing.tick_deadline_ms / 1000.0, sc.timing.startup_timeout_s, realtime_hz)
    started = clock.now()
    outcome, _ = asyncio.run(run_lockstep(core, port, clock, pacing, Stop()))
    core.end(outcome)  # the world's own RF ledger, as a fleet's world audits it at the end
    run_s = clock.now() - started
    timing = Timing(ticks_per_s=round(core.state.tick / run_s, 1) if run_s > 0 else None, run_s=round(run_s, 4))
    return core.summary(outcome, timing, rejected=0)


def run_inproc(sc: Scenario, seed: int, transcript: Transcript | None = None) -> RunSummary:
    """Run scenario sc with seed to its end in this process; returns the world's summary, audited.

    Every frame, act, observation, RF message and injector decision goes into the transcript (a
    fresh one unless given), and the ground-truth checkers read it.
    """
    tr = transcript if transcript is not None else Transcript(sc, seed)
    core = greeted_core(sc, seed)
    summary = drive(core, _Loops(core, seed, tr))
    return audited(msgspec.structs.replace(summary, engine="inproc"), tr)
