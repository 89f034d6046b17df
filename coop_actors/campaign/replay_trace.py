"""A recorded run again, in one process and in lockstep, on the schedule the run had (``coop trace replay``).

A wall-clock run is not reproduced by its seed: which ticks each creature acted on, which messages it
held when it did, and which acts reached the world in time were the machine's doing. The trace records
all three (every act with its `delivered` list, each frame's `acted`, each `late_act` event) and the
operator's live commands (each frame's `commands`), so this engine runs the same world core and the
same creature loops with those choices made as the run made them. The rest is deterministic, so the
replay gives the run's digest. A lockstep trace replays too, every act on time.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from coop_actors.audit import audited
from coop_actors.audit.from_trace import transcript_of
from coop_actors.audit.transcript import Decision, Transcript
from coop_actors.campaign.inproc import RUN_ID, _Loops, drive, greeted_core
from coop_actors.loop import CreatureLoop
from coop_actors.trace.load import run_meta
from coop_actors.trace.reader import TraceReader
from protocol.codec import rf_codec
from protocol.errors import CoopError
from protocol.messages import Act, Command, MsgId, Observation, RfMsg, Tick
from protocol.scenario import Scenario
from protocol.summary import RunSummary
from world_service.lockstep import WorldCore

__all__ = ["Replayed", "Schedule", "replay_trace", "schedule_of"]

# What of an act decides the run (the world's digest reads these): the replay's act must agree on them.
_DECIDING = ("inc", "heading", "speed", "arm", "sense", "rf_count", "delivered", "events", "plan")


@dataclass(slots=True)
class Schedule:
    """The choices a recorded run made that its seed does not."""

    acts: dict[tuple[str, int], Act] = field(default_factory=dict)  # (creature, tick) -> the act it made
    on_time: set[tuple[str, int]] = field(default_factory=set)  # the acts the world applied at their tick
    # A late act -> the frame its event is on, the order in it, and the world's tick when the act came: that tick,
    # or the one before when it came after that tick's step (its event then waits for the next frame).
    late: dict[tuple[str, int], tuple[int, int, int]] = field(default_factory=dict)
    commands: dict[int, list[Command]] = field(default_factory=dict)  # tick -> the live commands it opened with
    last_tick: int = 0
    digest: str = ""  # the run's, from its last frame
    wall_clock: bool = False

    def delivered(self, name: str, inc: int) -> dict[int, list[MsgId]]:
        """What one incarnation was handed at each tick it acted on."""
        return {t: list(a.delivered) for (n, t), a in self.acts.items() if n == name and a.inc == inc}


def schedule_of(tr: Transcript) -> Schedule:
    """The schedule of a recorded run's transcript."""
    sc = Schedule(last_tick=tr.last_tick, wall_clock=tr.wall_clock)
    for t, by in tr.acts.items():
        for name, act in by.items():
            sc.acts[(name, t)] = act
    for t, f in sorted(tr.frames.items()):
        sc.on_time.update((name, at) for name, at in f.acted.items())
        # Late acts as they reached the world: at which tick, and in which order (their events go in the digest).
        for i, ev in enumerate(f.events):
            if ev.kind == "late_act":
                sc.late[(ev.creature, ev.tick)] = (t, i, ev.tick + (ev.hops or 0))
        if f.commands:
            sc.commands[t] = list(f.commands)
        sc.digest = f.digest or sc.digest
    return sc


class _Scheduled(_Loops):
    """The in-process port, every choice the shell made in the run taken from its schedule."""

    def __init__(self, core: WorldCore, seed: int, transcript: Transcript, schedule: Schedule) -> None:
        self.sched = schedule  # before the loops are made: each takes its incarnation's script
        super().__init__(core, seed, transcript)
        self.arriving: dict[int, list[tuple[int, int, Act]]] = {}  # frame -> (order, world tick, late act)
        self.diverged: tuple[int, str, str] | None = None  # the first act the replay made otherwise

    def _loop(self, name: str, inc: int) -> CreatureLoop:
        loop = super()._loop(name, inc)
        loop.script = self.sched.delivered(name, inc)
        return loop

    def publish_tick(self, tick: Tick, obs: Mapping[str, Observation]) -> None:
        t, core, tr = tick.tick, self.core, self.tr
        for _, came, act in sorted(self.arriving.pop(t, []), key=lambda x: x[0]):
            # It reached the world at tick `came` (this one, or the last after its step): its events are kept, once.
            opened, core.tick = core.tick, came
            core.on_act(act)
            core.tick = opened
        tr.rosters.setdefault(t, list(tick.roster))
        heard: list[tuple[RfMsg, tuple[str, ...]]] = []
        for name, o in obs.items():
            creature, recorded = self.loops[name], self.sched.acts.get((name, t))
            tr.obs[(name, t)] = o
            if recorded is None or recorded.inc != creature.persona.inc:
                continue  # in the run it never acted on this tick (its loop was on a newer one, or stalled)
            out = creature.step(tick, o, 0)
            self._compare(t, name, recorded, out.act)
            sent = [rf_codec.decode(data, RUN_ID) for _, data in out.rf]
            heard.extend((msg, out.to) for msg in sent)
            tr.rf.extend(sent)
            tr.add_act(out.act)
            if (name, t) in self.sched.on_time:
                core.on_act(out.act)
            elif (name, t) in self.sched.late:
                frame, order, came = self.sched.late[(name, t)]
                self.arriving.setdefault(frame, []).append((order, came, out.act))
            if out.faults is not None:
                tr.decisions.extend(Decision(name, out.act.inc, item) for item in out.faults.items)
        self._hear(heard)
        # The commands the next tick opens with came in while this one was open.
        core.pending_cmds.extend(self.sched.commands.get(t + 1, []))

    def _compare(self, t: int, name: str, recorded: Act, made: Act) -> None:
        if self.diverged is not None:
            return
        for f in _DECIDING:
            if getattr(recorded, f) != getattr(made, f):
                self.diverged = (t, name, f)
                return


@dataclass(frozen=True, slots=True)
class Replayed:
    """A replay's summary (audited), the recorded run's digest, and where the replay first acted otherwise."""

    summary: RunSummary
    recorded_digest: str
    recorded_ticks: int
    diverged: tuple[int, str, str] | None  # (tick, creature, what of its act differed)
    wall_clock: bool
    cut_at: int | None = None  # the trace's writer did not finish: replayed up to this tick

    @property
    def same(self) -> bool:
        return self.summary.trace_digest == self.recorded_digest


def replay_trace(path: str | Path) -> Replayed:
    """Run the trace's run again on its own schedule; raises CoopError for a trace that cannot be replayed."""
    recorded = transcript_of(path)
    if not recorded.frames:
        raise CoopError(f"trace {str(path)!r} has no world frames to replay")
    schedule = schedule_of(recorded)
    with TraceReader(str(path)) as reader:
        # The scenario as it started: the operator's live changes are replayed from the frames, at their ticks.
        sc, seed = msgspec.convert(run_meta(reader).scenario_data, Scenario), recorded.seed
        cut_at = reader.cut_at
    # No further than the run's last whole tick: a run that ended there ends there again, a cut one stops at the cut.
    sc = msgspec.structs.replace(sc, max_ticks=min(sc.max_ticks, schedule.last_tick))
    tr = Transcript(sc, seed, wall_clock=schedule.wall_clock)
    core = greeted_core(sc, seed)
    core.ledger.late_ok = schedule.wall_clock
    core.pending_cmds.extend(schedule.commands.get(1, []))
    port = _Scheduled(core, seed, tr, schedule)
    # A wall-clock pace on a clock that jumps: the world never waits for an act the run did not apply in time.
    summary = drive(core, port, realtime_hz=1.0 if schedule.wall_clock else 0.0)
    tr.scenario = msgspec.structs.replace(sc, faults=core.plan)  # the audit reads the plan the run ended with
    summary = audited(msgspec.structs.replace(summary, engine="replay"), tr)
    return Replayed(summary, schedule.digest, schedule.last_tick, port.diverged, schedule.wall_clock, cut_at)
