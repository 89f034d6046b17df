"""The world's half of the lockstep, with no clock, bus or log: membership, commands, ticks, step, digest.

Both engines drive this one core: the fleet's world service (``world_service.service``) feeds it
what arrives over the bus, and the in-process engine feeds it the creature loops' acts directly.
``world_service.driver`` is the tick loop around it. Everything here is deterministic given the
scenario, the seed and the order of ticks; what arrives between two ticks may come in any order.
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from typing import Any, Literal

import msgspec

from protocol.codec import encode
from protocol.errors import CoopError
from protocol.faults import FaultPlan
from protocol.messages import (
    Act,
    AddObstacle,
    Bye,
    Command,
    Continue,
    Event,
    Hello,
    KillCreature,
    MoveObject,
    MoveTo,
    Pause,
    RemoveObject,
    Retrieve,
    RunEnd,
    SentCount,
    SentRange,
    Sleep,
    Tick,
    Verdicts,
    Wakeup,
    WorldFrame,
)
from protocol.scenario import Scenario
from protocol.summary import Outcome
from world_service.checkers import RfLedger, Violation, safety_violations
from world_service.commands import FAULT_COMMANDS, PLAN_COMMANDS, check_fault_command, live_plan, scheduled_to_command
from world_service.frames import frame_of, links_of, nearest_object, owed_of
from world_service.interventions import InterventionError, apply_intervention, check_command_target
from world_service.members import Member, Stepped, TickOut
from world_service.physics import step
from world_service.robot import RobotWorld
from world_service.run_summary import RunSummaries
from world_service.sensing import observe
from world_service.state import WorldState, initial_state, set_alive
from world_service.tasks import TaskBook
from world_service.uplink import Uplink, command_tag

__all__ = ["WORLD", "Member", "TickOut", "WorldCore"]

WORLD = "world"


class WorldCore(RunSummaries):
    """The world's state between ticks and the operations that move it from one tick to the next."""

    def __init__(self, scenario: Scenario, seed: int, run_id: str) -> None:
        self.sc = scenario
        self.seed = seed
        self.run_id = run_id
        self.state: WorldState = initial_state(scenario)
        self.members = {c.name: Member(c.name, c.kind, 1) for c in scenario.creatures}
        self.acts: dict[str, Act] = {}
        self.sense: dict[str, list[Any]] = {}
        self.pending_cmds: list[Command] = []
        self._live_cmds: dict[int, list[Command]] = {}  # tick -> the live commands taken as it opened
        self.scheduled = sorted(
            ((c.tick, i, scheduled_to_command(run_id, c, i)) for i, c in enumerate(scenario.commands)),
            key=lambda x: (x[0], x[1]),
        )
        self.tasks = TaskBook()
        self.events: list[Event] = []
        self._tick_events: dict[int, list[Event]] = {}  # by tick, until the tick's frame is made
        self.digest = hashlib.blake2b(digest_size=16)
        self.late_acts = self.tick = 0
        self.ledger = RfLedger(scenario.faults, seed)
        self.violations: list[Violation] = []
        self.byes: dict[str, Bye] = {}  # each incarnation's last word: its peak RSS and CPU time
        self.audit: tuple[int, list[Violation]] = (0, [])
        self.ended = False  # RunEnd sent: creatures now leave, and leaving is not dying
        self.plan: FaultPlan = scenario.faults  # changed only by an operator's live fault commands
        self.plan_changed = 0  # the tick it last changed at
        self.procs: list[tuple[Literal["kill", "restart"], str]] = []  # live kills and restarts, due now
        # With a radio range: what was sent since the last tick (each receiver's `owed`), and the tick's owed.
        self._fresh: dict[tuple[str, int, int], tuple[int, int]] = {}
        self._owed: tuple[int, dict[str, list[SentRange]]] = (0, {})
        self._stepped: Stepped | None = None  # the tick stepped last, while its frame is owed
        self.robot = RobotWorld(seed, self.state)  # the robot faults' own state: batteries, what was told
        self.paused = False  # the operator's Pause: no tick opens until Continue
        self.uplink = Uplink(scenario.operator)  # commands to creatures waiting for the operator's link

    # ------------------------------------------------------------------ what arrives between ticks

    def on_hello(self, msg: Hello) -> bool:
        """A creature is ready; True when this is news (it had not joined in this incarnation)."""
        m = self.members[msg.sender]
        if msg.inc != m.inc or m.joined:
            return False
        m.joined, m.pid, m.kind = True, msg.pid, msg.kind
        return True

    def on_act(self, msg: Act) -> None:
        """A creature's act; one for an older tick is only counted, one of an older incarnation ignored."""
        m = self.members[msg.sender]
        if msg.inc != m.inc:
            return  # an older incarnation, still flushing
        first = msg.rf_count - len(msg.rf_kinds)
        for i, kind in enumerate(msg.rf_kinds):
            self.ledger.on_sent(msg.sender, msg.inc, first + i, kind, msg.tick)
        if msg.rf_kinds and self.sc.faults.radio.on:
            self._fresh[(msg.sender, msg.inc, first)] = (len(msg.rf_kinds), msg.tick)
        m.rf_count = max(m.rf_count, msg.rf_count)
        m.counters = msg.counters
        if msg.tick == self.tick:
            self.acts[msg.sender] = msg
            return
        self.late_acts += 1
        if m.acted < msg.tick < self.tick:
            # On a wall clock the world does not wait: the act's motion is lost, its events are not (once,
            # though the creature may repeat the act).
            m.acted = msg.tick
            self.ledger.on_act(msg.sender, msg.inc, msg.tick, msg.delivered, msg.counters.rf_missing, late=True)
            self._event(Event(tick=msg.tick, kind="late_act", creature=msg.sender, hops=self.tick - msg.tick))
            for ev in msg.events:
                self._event(ev)

    def on_bye(self, msg: Bye) -> None:
        m = self.members[msg.sender]
        if msg.inc != m.inc:
            return
        m.counters = msg.counters
        m.joined = False
        self.byes[f"{msg.sender}.{msg.inc}"] = msg

    def on_gone(self, name: str) -> bool:
        """A creature's presence went; True when it had joined (and so is now dropped from the roster)."""
        m = self.members.get(name)
        if m is None or not m.joined:
            return False
        m.joined = False
        if not m.killing and not self.ended:
            # Not a scheduled kill: a crash, an outside SIGKILL, or a hung process whose lease ran out.
            # After RunEnd a creature leaves; its token may go before its Bye arrives (two keys, no order).
            self._event(Event(tick=self.tick, kind="died", creature=name))
            self.tasks.on_killed(name, self.tick)
        return True

    def validate(self, cmd: Command) -> None:
        """Raise InterventionError when an operator command names nothing that exists."""
        if isinstance(cmd, FAULT_COMMANDS):
            alive = [n for n, m in self.members.items() if m.alive]
            check_fault_command(self.members, alive, cmd)
        else:
            check_command_target(self.state, cmd)

    def accept(self, cmd: Command) -> None:
        """Queue a validated operator command for the next tick; pause and continue take effect at once."""
        if isinstance(cmd, Pause | Continue):
            if self.paused != isinstance(cmd, Pause):
                self.paused = not self.paused
                self._event(Event(tick=self.tick, kind="paused" if self.paused else "resumed", creature="operator"))
            return
        self.pending_cmds.append(cmd)

    # ------------------------------------------------------------------ one tick

    def roster(self) -> list[str]:
        return sorted(n for n, m in self.members.items() if m.alive and m.joined)

    def joined(self, name: str) -> bool:
        return self.members[name].joined

    def all_joined(self) -> bool:
        return all(m.joined for m in self.members.values())

    def waiting(self) -> list[str]:
        """The creatures on the roster that have not acted on this tick (a stalled loop's act comes late)."""
        t = self.tick
        return [n for n in self.roster() if n not in self.acts and not self.robot.stalled(n, self.members[n].inc, t)]

    @property
    def finished(self) -> bool:
        """Every task has ended and no command is still to come."""
        return self.tasks.all_ended(self.tick) and not (self.scheduled or self.pending_cmds or self.uplink.held)

    def open_tick(self) -> int:
        """Start the next tick; returns its number."""
        self.tick = self.state.tick + 1
        return self.tick

    def killing(self, name: str) -> None:
        """A scheduled kill is under way: its liveliness going is no death."""
        self.members[name].killing = True

    def killed(self, name: str, t: int) -> None:
        m = self.members[name]
        m.alive, m.joined = False, False
        self.state = set_alive(self.state, name, False)
        self.tasks.on_killed(name, t)
        self._event(Event(tick=t, kind="killed", creature=name))

    def restarting(self, name: str) -> int:
        """A new incarnation of name is starting; returns its number."""
        m = self.members[name]
        m.inc += 1
        m.alive, m.joined, m.asleep, m.killing = True, False, False, False
        # The manifest counts the new incarnation's messages from zero: the old count would have every
        # receiver wait out its RF deadline for messages the new incarnation never sent.
        m.rf_count = 0
        return m.inc

    def restarted(self, name: str, t: int) -> None:
        self.state = set_alive(self.state, name, True)
        self._event(Event(tick=t, kind="restarted", creature=name))

    def take_commands(self, t: int) -> tuple[dict[str, list[Command]], list[InterventionError]]:
        """Carry out the commands due at t; returns each creature's commands and the refused interventions."""
        due: list[Command] = []
        while self.scheduled and self.scheduled[0][0] <= t:
            due.append(self.scheduled.pop(0)[2])
        if self.pending_cmds:  # on the tick's frame: a replay gives them back here
            self._live_cmds[t] = list(self.pending_cmds)
        due, held = self.uplink.route(t, [*due, *self.pending_cmds])
        self.pending_cmds = []
        for c, at in held:  # on the operator's link until its next window: told, with the ticks it waits
            self._event(Event(tick=t, kind="uplink_held", creature=c.creature, reason=command_tag(c), hops=at - t))
        per: dict[str, list[Command]] = {}
        refused: list[InterventionError] = []
        for cmd in due:
            if isinstance(cmd, PLAN_COMMANDS):
                self.plan, text = live_plan(self.plan, cmd, t)
                self.ledger.plan, self.plan_changed = self.plan, t
                self._event(Event(tick=t, kind="faults_changed", creature="operator", reason=text))
                continue
            if isinstance(cmd, FAULT_COMMANDS):
                self.procs.append(("kill" if isinstance(cmd, KillCreature) else "restart", cmd.creature))
                continue
            if isinstance(cmd, MoveObject | AddObstacle | RemoveObject):
                try:
                    self.state = apply_intervention(self.state, cmd)
                    self._event(
                        Event(
                            tick=t, kind="intervention", creature="operator", object=cmd.name, reason=command_tag(cmd)
                        )
                    )
                except InterventionError as exc:
                    refused.append(exc)
                continue
            if isinstance(cmd, Pause | Continue):
                continue  # carried out by accept, as they came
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
        self.acts = {}
        return self.robot.hold_for_stalls(t, per, {n: m.inc for n, m in self.members.items()}), refused

    def tick_message(self, t: int, cmds: dict[str, list[Command]], targets: Sequence[str]) -> TickOut:
        """Tick t as it leaves: the public tick (RF manifest, roster) and each target's own observation."""
        sent = [SentCount(n, m.inc, m.rf_count) for n, m in sorted(self.members.items()) if m.rf_count]
        live = self.plan if self.plan_changed else None
        tick = Tick(run=self.run_id, sender=WORLD, inc=0, seq=t, tick=t, sent=sent, roster=self.roster(), faults=live)
        links = links_of(self.sc.faults.radio, self.state, targets)
        self.ledger.on_links(t, links)
        if self._owed[0] != t:
            self._owed, self._fresh = (t, owed_of(self._fresh, self.ledger.reach)), {}
        owed = self._owed[1]
        obs = {
            n: msgspec.structs.replace(
                observe(self.state, n, self.sense.get(n, ()), run=self.run_id, tick=t, commands=cmds.get(n, ())),
                to=n,
                links=links.get(n, []),
                owed=owed.get(n, []),
            )
            for n in targets
        }
        if not self.plan.robot.is_empty:
            incs = {n: self.members[n].inc for n in targets}
            obs, faults = self.robot.sense(self.plan.robot, self.state, incs, obs)
            for ev in faults:
                self._event(ev)
        return TickOut(tick, obs)

    def missed(self, names: Sequence[str]) -> None:
        for n in names:
            self.members[n].missed += 1

    def close_tick(self, t: int) -> WorldFrame:
        """Apply every act of tick t at once with the pure step; returns the tick's frame (digest in hand)."""
        self.step_tick(t)
        return self.frame_of_step()

    def step_tick(self, t: int) -> None:
        """Apply every act of tick t at once with the pure step; its frame is owed until frame_of_step()."""
        actions = {n: a for n, a in self.acts.items() if self.members[n].alive}
        for name, act in sorted(actions.items()):
            m = self.members[name]
            m.acted = t
            self.ledger.on_act(name, act.inc, t, act.delivered, act.counters.rf_missing)
            for ev in act.events:
                if ev.kind == "stuck" and ev.object is None and ev.x is not None and ev.y is not None:
                    # Observer's annotation: the creature only knows UNKNOWN; the trace names the object.
                    ev = msgspec.structs.replace(ev, object=nearest_object(self.state, ev.x, ev.y))
                if m.asleep and ev.kind == "task_started":
                    self.violations.append(Violation("asleep_acting", t, f"{name} started a task while asleep"))
                self._event(ev)
        self.sense = {n: list(a.sense) for n, a in actions.items() if a.sense}
        robot, before = self.plan.robot, self.state
        if not robot.is_empty:
            actions, faults = self.robot.act(robot, before, actions, {n: self.members[n].inc for n in actions})
            for ev in faults:
                self._event(ev)
        self.state, world_events = step(before, actions)
        for ev in world_events:
            self._event(ev)
        for ev in self.robot.drain(robot, before, self.state, world_events) if not robot.is_empty else ():
            self._event(ev)
            if ev.reason == "flat":
                self.procs.append(("kill", ev.creature))  # a flat battery stops it for good, next tick
        live = self.plan if self.plan_changed == t else None
        self._stepped = Stepped(t, self.state, actions, self._events_of(t), live)

    def frame_of_step(self) -> WorldFrame:
        """The frame of the tick step_tick() stepped last: its safety checks and its digest.

        It reads only what the step left (the next tick's commands may already have changed the state),
        so the tick loop can publish the next tick first and do this while the creatures work.
        """
        done = self._stepped
        if done is None:
            raise CoopError("frame_of_step: no tick stepped since the last frame")
        self._stepped = None
        if len(self.violations) < 100:
            self.violations.extend(safety_violations(done.state))
        plans = {n: a.plan for n, a in done.actions.items()}
        frame = frame_of(self.run_id, done.state, done.events, plans)
        self._digest(done.tick, done.actions, frame)
        acted, t = {n: a.tick for n, a in done.actions.items()}, done.tick
        return msgspec.structs.replace(
            frame, digest=self.digest.hexdigest(), faults=done.live, acted=acted, commands=self._live_cmds.pop(t, [])
        )

    def _event(self, ev: Event) -> None:
        self.events.append(ev)
        self._tick_events.setdefault(ev.tick, []).append(ev)
        self.tasks.on_event(ev)

    def _events_of(self, t: int) -> list[Event]:
        """Tick t's events for its frame, after older ticks' leftovers (a late act's, whose frames are out)."""
        events: list[Event] = []
        for old in sorted(k for k in self._tick_events if k <= t):
            events.extend(self._tick_events.pop(old))
        return events

    def _digest(self, t: int, actions: dict[str, Act], frame: WorldFrame) -> None:
        # Only what is deterministic goes in: no wall-clock, pids, ports or counters of the bus.
        self.digest.update(t.to_bytes(4, "little"))
        for name, a in sorted(actions.items()):
            self.digest.update(
                encode((name, a.inc, a.heading, a.speed, a.arm, a.sense, a.rf_count, a.delivered, a.events, a.plan))
            )
        self.digest.update(encode((frame.bodies, frame.objects, frame.events)))

    # ------------------------------------------------------------------ the end

    def envelope(self) -> dict[str, Any]:
        """The envelope of a message the world sends now."""
        return {"run": self.run_id, "sender": WORLD, "inc": 0, "seq": self.tick, "tick": self.tick}

    def end(self, outcome: Outcome) -> tuple[Verdicts, RunEnd]:
        """Close the run: audit the RF ledger; returns the checkers' verdicts and the RunEnd to send."""
        self.audit = self.ledger.audit(self.state.tick)
        checked, rf_violations = self.audit
        verdicts = Verdicts(
            **self.envelope(),
            outcome=outcome,
            checked={"rf_delivery": checked, "safety": self.state.tick},
            failed=[*self.violations, *rf_violations][:200],
        )
        self.ended = True
        return verdicts, RunEnd(**self.envelope(), outcome=outcome)
