"""The budgeted control loop of one creature, without any I/O.

It holds what the radio heard, applies the injector's decisions, decides when every
message due at a tick is in hand, runs the brain under the ops, state and RF budgets,
and produces what the shell must publish. The shell only moves bytes.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass, field

import msgspec

from coop_actors.behaviours import Memory, Persona, decide, initial_memory, trim_memory
from protocol.codec import encode
from protocol.faults import FaultPlan
from protocol.faults import decide as fault_decide
from protocol.messages import Act, Counters, FaultDecisions, FaultItem, MsgId, Observation, RfMsg, Tick
from protocol.scenario import Budget

__all__ = ["CreatureLoop", "TickOutput"]

MAX_SEEN_SENDERS = 4096  # bounds the reception bookkeeping of one creature


@dataclass(slots=True)
class _Link:
    """Reception state of one (sender, incarnation): which seqs have been heard."""

    contiguous: int = 0  # every seq below this has been heard
    ahead: set[int] = field(default_factory=set)

    def add(self, seq: int) -> bool:
        if seq < self.contiguous or seq in self.ahead:
            return False
        self.ahead.add(seq)
        while self.contiguous in self.ahead:
            self.ahead.remove(self.contiguous)
            self.contiguous += 1
        return True


@dataclass(frozen=True, slots=True)
class TickOutput:
    """What the shell publishes for one tick, in this order: rf, act, faults trace."""

    rf: list[tuple[str, bytes]]
    act: Act
    faults: FaultDecisions | None


def _kind(msg: RfMsg) -> str:
    return type(msg).__struct_config__.tag  # type: ignore[return-value]


class CreatureLoop:
    """One creature's lockstep control loop: reception, faults, budgets, brain."""

    def __init__(self, persona: Persona, budget: Budget, plan: FaultPlan, seed: int) -> None:
        self.persona = persona
        self.budget = budget
        self.plan = plan
        self.seed = seed
        self.memory: Memory = initial_memory(persona)
        self.links: dict[tuple[str, int], _Link] = {}
        self._due: list[tuple[int, str, int, int, int, RfMsg]] = []  # (due, sender, inc, seq, copy, msg)
        self._decisions: list[FaultItem] = []
        self._outbox: list[RfMsg] = []
        self.rf_count = 0
        self.c = _Counts()
        self.last_tick = 0
        self.last_act: Act | None = None

    # ------------------------------------------------------------------ reception

    def receive(self, msg: RfMsg) -> None:
        """Record one RF message heard on the bus and apply the injector's decision to it."""
        me = self.persona.name
        if msg.sender == me:
            return
        key = (msg.sender, msg.inc)
        link = self.links.get(key)
        if link is None:
            if len(self.links) >= MAX_SEEN_SENDERS:
                self.c.queue_overflow += 1
                return
            link = self.links[key] = _Link()
        if not link.add(msg.seq):
            return  # the bus itself repeated it; only injected copies count as duplicates
        kind = _kind(msg)
        d = fault_decide(self.plan, self.seed, kind, msg.sender, msg.inc, msg.seq, me, msg.tick)
        self._decisions.append(FaultItem(MsgId(msg.sender, msg.inc, msg.seq), kind, msg.tick, list(d.due), d.cause))
        if d.dropped:
            self.c.rf_dropped += 1
            return
        if len(d.due) > 1:
            self.c.rf_duplicated += 1
        for copy, due in enumerate(d.due):
            heapq.heappush(self._due, (due, msg.sender, msg.inc, msg.seq, copy, msg))

    def missing(self, tick: Tick) -> int:
        """How many messages the tick's manifest names that have not been heard yet."""
        missing = 0
        me = self.persona.name
        for sc in tick.sent:
            if sc.sender == me:
                continue
            link = self.links.get((sc.sender, sc.inc))
            if link is None:
                missing += sc.count
            elif link.contiguous < sc.count:
                missing += sc.count - link.contiguous - sum(1 for seq in link.ahead if seq < sc.count)
        return missing

    # ------------------------------------------------------------------ one tick

    def step(self, tick: Tick, obs: Observation, missing: int = 0) -> TickOutput:
        """Run the brain for tick (all messages due are in hand, or `missing` were given up on)."""
        t = tick.tick
        self.c.rf_missing += missing
        inbox: list[RfMsg] = []
        delivered: list[MsgId] = []
        while self._due and self._due[0][0] <= t:
            due, sender, inc, seq, _copy, msg = heapq.heappop(self._due)
            if due < t:
                self.c.rf_late += 1
            inbox.append(msg)
            delivered.append(MsgId(sender, inc, seq))
        self.c.rf_delivered += len(inbox)
        roster = tick.roster or [self.persona.name]
        out, memory = decide(obs, inbox, roster, self.memory, self.persona, self.budget.ops)
        if out.deferred:
            self.c.ops_overruns += 1
        memory, size = self._fit_state(memory)
        self.memory = memory
        rf = self._send(t, out.rf)
        faults = None
        if self._decisions:
            faults = FaultDecisions(
                run=self.persona.run,
                sender=self.persona.name,
                inc=self.persona.inc,
                seq=t,
                tick=t,
                receiver=self.persona.name,
                items=self._decisions,
            )
            self._decisions = []
        act = Act(
            run=self.persona.run,
            sender=self.persona.name,
            inc=self.persona.inc,
            seq=t,
            tick=t,
            heading=out.heading,
            speed=out.speed,
            arm=out.arm,
            sense=out.sense,
            rf_count=self.rf_count,
            delivered=delivered,
            events=out.events,
            counters=self.c.snapshot(),
            ops=out.ops,
            state_bytes=size,
            plan=out.plan,
            rf_kinds=[kind for kind, _ in rf],
        )
        self.last_tick = t
        self.last_act = act
        return TickOutput(rf=rf, act=act, faults=faults)

    def _fit_state(self, memory: Memory) -> tuple[Memory, int]:
        size = len(encode(memory))
        if size <= self.budget.state_bytes:
            return memory, size
        self.c.state_overruns += 1
        for _ in range(64):
            memory = trim_memory(memory)
            size = len(encode(memory))
            if size <= self.budget.state_bytes:
                break
        return memory, size

    def _send(self, t: int, fresh: Sequence[RfMsg]) -> list[tuple[str, bytes]]:
        """Send the outbox in order within the RF byte budget; the rest waits for the next tick."""
        queue = self._outbox + list(fresh)
        self._outbox = []
        sent: list[tuple[str, bytes]] = []
        spent = 0
        for i, msg in enumerate(queue):
            if msg.tick != t:
                msg = msgspec.structs.replace(msg, tick=t)  # the envelope says when it really went out
            data = encode(msg)
            if len(data) > self.budget.rf_bytes:
                # Can never fit a frame: drop it, but keep seqs contiguous with an empty chirp in its place.
                self.c.rf_overruns += 1
                msg = _placeholder(msg)
                data = encode(msg)
            if spent + len(data) > self.budget.rf_bytes and sent:
                self._outbox = queue[i:]
                self.c.rf_deferred += len(self._outbox)
                self.c.rf_overruns += 1
                break
            spent += len(data)
            sent.append((_kind(msg), data))
            self.rf_count += 1
            self.c.rf_sent += 1
            self.c.rf_bytes += len(data)
        return sent

    def counters(self) -> Counters:
        return self.c.snapshot()


def _placeholder(msg: RfMsg) -> RfMsg:
    from protocol.messages import Chirp

    return Chirp(run=msg.run, sender=msg.sender, inc=msg.inc, seq=msg.seq, tick=msg.tick, x=0, y=0)


@dataclass(slots=True)
class _Counts:
    """Mutable counters behind the immutable Counters snapshot sent with each act."""

    rf_sent: int = 0
    rf_bytes: int = 0
    rf_delivered: int = 0
    rf_dropped: int = 0
    rf_duplicated: int = 0
    rf_deferred: int = 0
    rf_late: int = 0
    ops_overruns: int = 0
    state_overruns: int = 0
    rf_overruns: int = 0
    rejected: int = 0
    queue_overflow: int = 0
    rf_missing: int = 0

    def snapshot(self) -> Counters:
        return Counters(
            self.rf_sent,
            self.rf_bytes,
            self.rf_delivered,
            self.rf_dropped,
            self.rf_duplicated,
            self.rf_deferred,
            self.rf_late,
            self.ops_overruns,
            self.state_overruns,
            self.rf_overruns,
            self.rejected,
            self.queue_overflow,
            self.rf_missing,
        )
