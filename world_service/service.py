"""The world service process: lockstep clock, barrier, physics and sensing over the bus.

Each tick: carry out process faults and operator commands due, send every creature its
tick and observation, wait until every live creature has acted (or died, or the
deadline passed), then apply all actions at once with the pure ``step``.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
import signal
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, cast

import msgspec
import structlog
import zenoh

from protocol.codec import act_codec, cmd_codec, encode, proc_codec
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import (
    Act,
    AddObstacle,
    Bye,
    CmdReply,
    Command,
    Counters,
    Event,
    Hello,
    MoveObject,
    MoveTo,
    Observation,
    ProcDone,
    ProcRequest,
    RemoveObject,
    Retrieve,
    RunEnd,
    SentCount,
    Sleep,
    Tick,
    Verdicts,
    Wakeup,
    WorldFrame,
)
from protocol.scenario import Scenario, ScheduledCommand
from protocol.transport import Bus, Handoff, PhaseMarks, Waker, client_config
from world_service.checkers import RfLedger, Violation, safety_violations
from world_service.frames import frame_of, nearest_object
from world_service.interventions import InterventionError, apply_intervention, check_command_target
from world_service.physics import step
from world_service.sensing import observe
from world_service.state import WorldState, initial_state, set_alive
from world_service.tasks import TaskBook

__all__ = ["WorldOptions", "run_world", "scheduled_to_command"]

log = structlog.get_logger("coop.world")

RESEND_S = 0.1  # repeat a tick to creatures that have not acted after this long
BYE_WAIT_S = 5.0  # only waited out when creatures are slow to say bye
WORLD = "world"


@dataclass(frozen=True, slots=True)
class WorldOptions:
    """How the world service is started."""

    run_id: str
    seed: int
    connect: list[str]
    summary_path: str
    config_file: str | None = None
    launch_time: float = 0.0  # time.monotonic() of the launcher at launch
    realtime_hz: float = 0.0
    peer: bool = False  # a peer session (the peer bus profile) instead of a client of the router


def scheduled_to_command(run: str, sc: ScheduledCommand, seq: int) -> Command:
    """Turn a scenario's scheduled command into the wire command the operator CLI would send."""
    env: dict[str, Any] = {"run": run, "sender": "operator", "inc": 0, "seq": seq, "tick": sc.tick}
    x, y = round(sc.x), round(sc.y)
    match sc.cmd:
        case "retrieve":
            return Retrieve(**env, creature=sc.creature or "", object=sc.object or "")
        case "move":
            return MoveTo(**env, creature=sc.creature or "", x=x, y=y)
        case "sleep":
            return Sleep(**env, creature=sc.creature or "")
        case "wakeup":
            return Wakeup(**env, creature=sc.creature or "")
        case "move-object":
            return MoveObject(**env, name=sc.object or "", x=x, y=y)
        case "add-obstacle":
            return AddObstacle(**env, name=sc.object or "", shape=sc.shape, size=round(sc.size), x=x, y=y)
        case "remove":
            return RemoveObject(**env, name=sc.object or "")
    raise AssertionError(sc.cmd)


@dataclass(slots=True)
class _Member:
    name: str
    kind: str
    inc: int
    alive: bool = True
    joined: bool = False
    pid: int = 0
    counters: Counters = field(default_factory=Counters)
    missed: int = 0
    rf_count: int = 0
    asleep: bool = False
    killing: bool = False


class World:
    """The world service's state and its tick loop."""

    def __init__(self, opts: WorldOptions, scenario: Scenario, bus: Bus) -> None:
        self.opts = opts
        self.sc = scenario
        self.bus = bus
        self.keys = Keys(opts.run_id)
        self.state: WorldState = initial_state(scenario)
        self.members = {c.name: _Member(c.name, c.kind, 1) for c in scenario.creatures}
        self.acts: dict[str, Act] = {}
        self.sense: dict[str, list[Any]] = {}
        self.pending_cmds: list[Command] = []
        self.scheduled = sorted(
            ((c.tick, i, scheduled_to_command(opts.run_id, c, i)) for i, c in enumerate(scenario.commands)),
            key=lambda x: (x[0], x[1]),
        )
        self.tasks = TaskBook()
        self.events: list[Event] = []
        self._tick_events: dict[int, list[Event]] = {}  # by tick, until the tick's frame is made
        self.digest = hashlib.blake2b(digest_size=16)
        self.wake = Waker()
        self.proc_done: dict[tuple[str, str], ProcDone] = {}
        self.stopping = False
        self.late_acts = 0
        self.log = log.bind(run=opts.run_id, creature=WORLD)
        self.first_tick_at = 0.0
        self.tick = 0
        self.ledger = RfLedger(scenario.faults, opts.seed)
        self.violations: list[Violation] = []
        self.peak_rss_kb: dict[str, int] = {}
        self.audit: tuple[int, list[Violation]] = (0, [])
        self.act_in: Handoff | None = None  # set once the act subscription exists
        self.ended = False  # RunEnd sent: creatures now leave, and leaving is not dying
        self.phases = PhaseMarks(WORLD)

    # ------------------------------------------------------------------ inputs (on the loop)

    def on_act(self, key: str, msg: Hello | Act | Bye) -> None:
        m = self.members.get(msg.sender)
        if m is None:
            self.bus.rejects.reject(
                "act", key, DecodeError("unknown_creature", f"act: no creature named {msg.sender!r}"), 0
            )
            return
        if msg.inc != m.inc:
            return  # an older incarnation, still flushing
        if isinstance(msg, Hello):
            if not m.joined:
                m.joined, m.pid, m.kind = True, msg.pid, msg.kind
                self.log.info("creature_joined", creature=msg.sender, inc=msg.inc, pid=msg.pid)
        elif isinstance(msg, Act):
            first = msg.rf_count - len(msg.rf_kinds)
            for i, kind in enumerate(msg.rf_kinds):
                self.ledger.on_sent(msg.sender, msg.inc, first + i, kind, msg.tick)
            m.rf_count = max(m.rf_count, msg.rf_count)
            m.counters = msg.counters
            if msg.tick == self.tick:
                self.acts[msg.sender] = msg
            else:
                self.late_acts += 1
        else:
            m.counters = msg.counters
            m.joined = False
            if msg.peak_rss_kb:
                self.peak_rss_kb[f"{msg.sender}.{msg.inc}"] = msg.peak_rss_kb
        self.wake.set()

    def on_liveliness(self, key: str, alive: bool) -> None:
        name = self.keys.name_in(key)
        m = self.members.get(name)
        if m is not None and not alive and m.joined:
            m.joined = False
            if not m.killing and not self.ended:
                # Not a scheduled kill: a crash, an outside SIGKILL, or a hung process whose lease ran out.
                # After RunEnd a creature leaves; its token may go before its Bye arrives (two keys, no order).
                self._event(Event(tick=self.tick, kind="died", creature=name))
                self.tasks.on_killed(name, self.tick)
            self.log.warning("creature_gone", creature=name, tick=self.tick, scheduled=m.killing)
        self.wake.set()

    def on_proc(self, _key: str, msg: ProcRequest | ProcDone) -> None:
        if isinstance(msg, ProcDone):
            self.proc_done[(msg.action, msg.creature)] = msg
            self.wake.set()

    def on_query(self, query: zenoh.Query) -> None:
        with query:
            payload = query.payload
            data = payload.to_bytes() if payload is not None else b""
            try:
                cmd = cmd_codec.decode(data, self.opts.run_id)
                self._validate(cmd)
            except (DecodeError, InterventionError) as exc:
                if isinstance(exc, DecodeError):
                    self.bus.rejects.reject("cmd", str(query.key_expr), exc, len(data))
                query.reply(query.key_expr, encode(CmdReply(ok=False, tick=self.tick, error=str(exc))))
                return
            self.pending_cmds.append(cmd)
            query.reply(query.key_expr, encode(CmdReply(ok=True, tick=self.tick + 1)))

    def _validate(self, cmd: Command) -> None:
        check_command_target(self.state, cmd)

    # ------------------------------------------------------------------ the tick loop

    def _all_acted(self) -> bool:
        """Whether every live creature has acted; until then acts wake the loop only once they may all be here."""
        if self.act_in is None:
            return all(n in self.acts for n in self.roster())
        return self.act_in.expect(lambda: sum(1 for n in self.roster() if n not in self.acts)) == 0

    @property
    def finished(self) -> bool:
        """Every task has ended and no command is still to come."""
        return self.tasks.all_ended and not self.scheduled and not self.pending_cmds

    def roster(self) -> list[str]:
        return sorted(n for n, m in self.members.items() if m.alive and m.joined)

    async def _until(self, done: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while not done():
            left = deadline - time.monotonic()
            if left <= 0 or self.stopping:
                return done()
            await self.wake.wait(left)
        return True

    async def startup(self) -> bool:
        ok = await self._until(lambda: all(m.joined for m in self.members.values()), self.sc.timing.startup_timeout_s)
        if not ok:
            missing = [n for n, m in self.members.items() if not m.joined]
            self.log.error("startup_incomplete", missing=missing)
        return ok

    async def _process_faults(self, t: int) -> None:
        for k in self.sc.faults.kills:
            if k.tick == t and self.members[k.creature].alive:
                self.members[k.creature].killing = True
                await self._proc("kill", k.creature, 0)
                m = self.members[k.creature]
                m.alive, m.joined = False, False
                self.state = set_alive(self.state, k.creature, False)
                self.tasks.on_killed(k.creature, t)
                self._event(Event(tick=t, kind="killed", creature=k.creature))
            if k.restart == t and not self.members[k.creature].alive:
                m = self.members[k.creature]
                m.inc += 1
                m.alive, m.joined, m.asleep, m.killing = True, False, False, False
                await self._proc("restart", k.creature, m.inc)
                await self._until(lambda m=m: m.joined, self.sc.timing.startup_timeout_s)  # type: ignore[misc]
                self.state = set_alive(self.state, k.creature, True)
                self._event(Event(tick=t, kind="restarted", creature=k.creature))

    def _envelope(self) -> dict[str, Any]:
        """The envelope of a message the world sends now."""
        return {"run": self.opts.run_id, "sender": WORLD, "inc": 0, "seq": self.tick, "tick": self.tick}

    async def _proc(self, action: Literal["kill", "restart"], creature: str, inc: int) -> None:
        self.proc_done.pop((action, creature), None)
        req = ProcRequest(
            **self._envelope(),
            action=action,
            creature=creature,
            new_inc=inc,
        )
        self.bus.put(self.keys.proc, req)
        if not await self._until(lambda: (action, creature) in self.proc_done, 10.0):
            self.log.error("proc_fault_unconfirmed", action=action, target=creature)

    def _commands_for(self, t: int) -> dict[str, list[Command]]:
        due: list[Command] = []
        while self.scheduled and self.scheduled[0][0] <= t:
            due.append(self.scheduled.pop(0)[2])
        due.extend(self.pending_cmds)
        self.pending_cmds = []
        per: dict[str, list[Command]] = {}
        for cmd in due:
            if isinstance(cmd, MoveObject | AddObstacle | RemoveObject):
                try:
                    self.state = apply_intervention(self.state, cmd)
                    self._event(
                        Event(
                            tick=t,
                            kind="intervention",
                            creature="operator",
                            object=cmd.name,
                            reason=str(type(cmd).__struct_config__.tag),
                        )
                    )
                except InterventionError as exc:
                    self.log.warning("intervention_refused", error=str(exc), tick=t)
                continue
            m = self.members.get(cmd.creature)
            if m is None or not m.alive:
                continue
            if isinstance(cmd, Retrieve) and not m.asleep:
                self.tasks.add(cmd.creature, "retrieve", cmd.object, t)
            elif isinstance(cmd, MoveTo) and not m.asleep:
                self.tasks.add(cmd.creature, "move", f"{cmd.x},{cmd.y}", t)
            elif isinstance(cmd, Sleep):
                m.asleep = True
                self._event(Event(tick=t, kind="slept", creature=cmd.creature))
            elif isinstance(cmd, Wakeup):
                m.asleep = False
                self._event(Event(tick=t, kind="woke", creature=cmd.creature))
            per.setdefault(cmd.creature, []).append(cmd)
        return per

    def _event(self, ev: Event) -> None:
        self.events.append(ev)
        self._tick_events.setdefault(ev.tick, []).append(ev)
        self.tasks.on_event(ev)

    def _publish_tick(self, t: int, cmds: dict[str, list[Command]], targets: list[str]) -> None:
        run = self.opts.run_id
        sent = [SentCount(n, m.inc, m.rf_count) for n, m in sorted(self.members.items()) if m.rf_count]
        obs: dict[str, msgspec.Raw] = {}
        for name in targets:
            fields = cast(dict[str, Any], observe(self.state, name, self.sense.get(name, ())))
            o = Observation(run=run, sender=WORLD, inc=0, seq=t, tick=t, commands=cmds.get(name, []), **fields)
            obs[name] = msgspec.Raw(encode(o))
        self.bus.put(
            self.keys.tick, Tick(run=run, sender=WORLD, inc=0, seq=t, tick=t, sent=sent, roster=self.roster(), obs=obs)
        )

    async def run(self) -> str:
        if not await self.startup():
            return "startup_failed"
        realtime = self.opts.realtime_hz > 0
        period = 1.0 / self.opts.realtime_hz if realtime else 0.0
        deadline_s = self.sc.timing.tick_deadline_ms / 1000.0
        outcome = "max_ticks"
        while self.tick < self.sc.max_ticks and not self.stopping:
            t = self.tick = self.state.tick + 1
            self.phases.mark("start", t)
            await self._process_faults(t)
            cmds = self._commands_for(t)
            self.acts = {}
            roster = self.roster()
            self._publish_tick(t, cmds, roster)
            self.phases.mark("published", t)
            if t == 1:
                self.first_tick_at = time.monotonic()
            tick_start = time.monotonic()
            if realtime:
                # A fixed schedule, not a fixed sleep: step time does not stretch the period.
                due = self.first_tick_at + t * period
                await self._until(lambda: False, max(0.0, due - time.monotonic()))
            else:
                while True:
                    if self._all_acted():
                        break
                    waiting = [n for n in self.roster() if n not in self.acts]
                    left = deadline_s - (time.monotonic() - tick_start)
                    if left <= 0:
                        for n in waiting:
                            self.members[n].missed += 1
                        self.log.warning("tick_missed", tick=t, waiting=waiting)
                        break
                    if await self._until(self._all_acted, min(RESEND_S, left)):
                        break
                    self._publish_tick(t, cmds, [n for n in self.roster() if n not in self.acts])
                if self.act_in is not None:
                    self.act_in.wake_at = 1  # hellos, byes and late acts wake the loop again
            self.phases.mark("acted", t)
            self._step(t)
            if self.finished:
                outcome = "done"
                break
        if self.stopping:
            outcome = "interrupted"
        return outcome

    def _step(self, t: int) -> None:
        actions = {n: a for n, a in self.acts.items() if self.members[n].alive}
        for name, act in sorted(actions.items()):
            m = self.members[name]
            self.ledger.on_act(name, act.inc, t, act.delivered)
            for ev in act.events:
                if ev.kind == "stuck" and ev.object is None and ev.x is not None and ev.y is not None:
                    # Observer's annotation: the creature only knows UNKNOWN; the trace names the object.
                    ev = msgspec.structs.replace(ev, object=nearest_object(self.state, ev.x, ev.y))
                if m.asleep and ev.kind == "task_started":
                    self.violations.append(Violation("asleep_acting", t, f"{name} started a task while asleep"))
                self._event(ev)
        self.sense = {n: list(a.sense) for n, a in actions.items() if a.sense}
        self.state, world_events = step(self.state, actions)
        for ev in world_events:
            self._event(ev)
        if len(self.violations) < 100:
            self.violations.extend(safety_violations(self.state))
        frame = frame_of(self.opts.run_id, self.state, self._events_of(t), {n: a.plan for n, a in actions.items()})
        self._digest(t, actions, frame)
        if self.bus.has_subscribers(self.keys.trace_world):
            self.bus.put(self.keys.trace_world, msgspec.structs.replace(frame, digest=self.digest.hexdigest()))

    def _events_of(self, t: int) -> list[Event]:
        """Tick t's events for its frame; older ticks' leftovers go too (their frames are out)."""
        events = self._tick_events.pop(t, [])
        for old in [k for k in self._tick_events if k < t]:
            del self._tick_events[old]
        return events

    def _digest(self, t: int, actions: dict[str, Act], frame: WorldFrame) -> None:
        # Only what is deterministic goes in: no wall-clock, pids, ports or counters of the bus.
        self.digest.update(t.to_bytes(4, "little"))
        for name, a in sorted(actions.items()):
            self.digest.update(
                encode((name, a.inc, a.heading, a.speed, a.arm, a.sense, a.rf_count, a.delivered, a.events, a.plan))
            )
        self.digest.update(encode((frame.bodies, frame.objects, frame.events)))

    async def finish(self, outcome: str) -> None:
        self.audit = self.ledger.audit(self.state.tick)
        checked, rf_violations = self.audit
        failed = [*self.violations, *rf_violations][:200]
        verdicts = Verdicts(
            **self._envelope(),
            outcome=outcome,
            checked={"rf_delivery": checked, "safety": self.state.tick},
            failed=failed,
        )
        self.bus.put(self.keys.trace_world, verdicts)
        self.ended = True
        self.bus.put(
            self.keys.tick,
            RunEnd(**self._envelope(), outcome=outcome),
        )
        self.stopping = False
        await self._until(lambda: not any(m.joined for m in self.members.values()), BYE_WAIT_S)
        self.write_summary(outcome)
        self.phases.dump()

    def write_summary(self, outcome: str) -> None:
        Path(self.opts.summary_path).write_text(json.dumps(self.summary(outcome), indent=1))

    def summary(self, outcome: str) -> dict[str, Any]:
        """The run's summary as `coop run --json` prints it (without the launcher's processes)."""
        end = time.monotonic()
        ticks = self.state.tick
        run_s = end - self.first_tick_at if self.first_tick_at else 0.0
        results = self.tasks.results(ticks)
        if outcome == "done" and any(r.status != "done" for r in results):
            outcome = "failed"
        if outcome == "max_ticks" and any(r.status != "done" for r in results):
            outcome = "failed"
        checked, rf_violations = self.audit
        summary = {
            "run_id": self.opts.run_id,
            "seed": self.opts.seed,
            "scenario": self.sc.name,
            "max_ticks": self.sc.max_ticks,
            "faults": msgspec.to_builtins(self.sc.faults),
            "ticks": ticks,
            "outcome": outcome,
            "tasks": [msgspec.to_builtins(r) for r in results],
            "counters": {
                n: {**msgspec.to_builtins(m.counters), "missed_ticks": m.missed, "inc": m.inc}
                for n, m in sorted(self.members.items())
            },
            "world": {"rejected": self.bus.rejects.total, "late_acts": self.late_acts},
            "events": [msgspec.to_builtins(e) for e in self.events],
            "timing": {
                "startup_s": round(self.first_tick_at - self.opts.launch_time, 4)
                if self.opts.launch_time and self.first_tick_at
                else None,
                "ticks_per_s": round(ticks / run_s, 1) if run_s > 0 else None,
                "run_s": round(run_s, 4),
            },
            "trace_digest": self.digest.hexdigest(),
            "checks": {
                "rf_delivery": {
                    "checked": checked,
                    "violations": [_v(v) for v in rf_violations[:100]],
                    "count": len(rf_violations),
                },
                "safety": {"violations": [_v(v) for v in self.violations[:100]], "count": len(self.violations)},
            },
            "peak_rss_kb": self.peak_rss_kb,
        }
        return summary


def _v(v: Violation) -> dict[str, Any]:
    return {"checker": v.checker, "tick": v.tick, "detail": v.detail}


async def run_world(opts: WorldOptions, scenario: Scenario) -> str:
    """Run the world service until the run ends; returns the outcome."""
    loop = asyncio.get_running_loop()
    with Bus(client_config(opts.connect, opts.config_file, peer=opts.peer), opts.run_id, loop) as bus:
        world = World(opts, scenario, bus)

        def stop() -> None:
            world.stopping = True
            world.wake.set()

        for sig in (signal.SIGTERM, signal.SIGINT):
            loop.add_signal_handler(sig, stop)
        keys = world.keys
        world.act_in = bus.subscribe(keys.act_all, act_codec, world.on_act, sender_from_key=keys.name_in)
        bus.subscribe(keys.proc, proc_codec, world.on_proc)
        bus.watch_liveliness(keys.alive_all, world.on_liveliness)
        bus.declare_queryable(keys.cmd, world.on_query)
        bus.declare_token(keys.alive(WORLD))
        async with asyncio.TaskGroup() as tg:
            outcome = await tg.create_task(world.run())
        await world.finish(outcome)
        world.log.info("world_stopped", outcome=outcome, ticks=world.state.tick)
        return outcome
