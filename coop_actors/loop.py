"""The budgeted control loop of one creature, without any I/O.

It holds what the radio heard, applies the injector's decisions, decides when every
message due at a tick is in hand, runs the brain under the ops, state and RF budgets,
and produces what the shell must publish. The shell only moves bytes.

The brain spends the tick's ops stage by stage (``behaviours.brain`` says how each stage is cut
short); this loop then keeps the memory under the state budget by dropping the oldest memories,
and runs the sending stage on the ops left: each frame is charged for its bytes, and frames that
the ops or the RF byte budget cannot carry wait in the outbox, in order, for the next tick.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass, field

import msgspec

from coop_actors.behaviours import Memory, Persona, decide, initial_memory, trim_memory
from coop_actors.behaviours.tunables import RF_BYTES_PER_OP
from protocol.codec import encode
from protocol.faults import FaultPlan
from protocol.faults import decide as fault_decide
from protocol.messages import Act, Counters, FaultDecisions, FaultItem, MsgId, Observation, RfMsg, Tick
from protocol.radio import LINK_TICKS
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
        self._advance()
        return True

    def skip_to(self, count: int) -> None:
        """Count every seq below `count` as heard (they went out before this incarnation listened)."""
        if count > self.contiguous:
            self.contiguous = count
            self.ahead = {s for s in self.ahead if s >= count}
            self._advance()

    def _advance(self) -> None:
        while self.contiguous in self.ahead:
            self.ahead.remove(self.contiguous)
            self.contiguous += 1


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
        # The radio's range: whom this creature could hear at each recent tick (from its observations, for
        # the injector only), and what it heard before it knew that tick's links (decided once it does).
        self._hears: dict[int, dict[str, float]] = {}
        self._undecided: list[RfMsg] = []
        self._outbox: list[RfMsg] = []
        self.rf_count = 0
        self.c = _Counts()
        self.last_tick = 0
        self.last_act: Act | None = None
        # What the run id adds to each encoded message. It names the run on a shared bus, not anything a
        # creature knows or its radio would carry, so no budget counts it: were it counted, a run's
        # behaviour would depend on its id (a fleet's is longer than the in-process engine's).
        self._run_bytes = len(encode(persona.run)) - len(encode(""))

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
        if self.plan.radio.on and msg.tick not in self._hears and msg.tick > self.last_tick:
            self._undecided.append(msg)  # sent in a tick whose observation has not come yet
            return
        self._decide(msg)

    def _decide(self, msg: RfMsg) -> None:
        me = self.persona.name
        kind = _kind(msg)
        loss = self._hears.get(msg.tick, {}).get(msg.sender, 1.0) if self.plan.radio.on else 0.0
        d = fault_decide(self.plan, self.seed, kind, msg.sender, msg.inc, msg.seq, me, msg.tick, loss)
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
        return sum(self.unheard(tick).values())

    def unheard(self, tick: Tick) -> dict[str, int]:
        """Per sender incarnation (``name.inc``), the messages the tick's manifest names not heard yet."""
        missing: dict[str, int] = {}
        me = self.persona.name
        if self.last_tick == 0:
            # The first tick this incarnation sees: what its manifest counts went out before it was
            # listening (a restart joins a run in progress), so none of it is awaited, ever.
            # A message of this very tick may have been heard before the tick itself (its sender was
            # quicker): the link exists then, and still none of what the manifest counts is awaited.
            for sc in tick.sent:
                if sc.sender != me:
                    self.links.setdefault((sc.sender, sc.inc), _Link()).skip_to(sc.count)
        for sc in tick.sent:
            if sc.sender == me:
                continue
            link = self.links.get((sc.sender, sc.inc))
            n = sc.count if link is None else sc.count - link.contiguous - sum(1 for s in link.ahead if s < sc.count)
            if n > 0:
                missing[f"{sc.sender}.{sc.inc}"] = n
        return missing

    # ------------------------------------------------------------------ one tick

    def step(self, tick: Tick, obs: Observation, missing: int = 0) -> TickOutput:
        """Run the brain for tick (all messages due are in hand, or `missing` were given up on)."""
        t = tick.tick
        self.c.rf_missing += missing
        if self.plan.radio.on:
            self._hear(t, obs)
            obs = msgspec.structs.replace(obs, links=[])  # the brain never learns who is near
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
        unsent = frozenset(m.seq for m in self._outbox)
        out, memory = decide(obs, inbox, roster, self.memory, self.persona, self.budget.ops, self.budget.inbox, unsent)
        self.c.inbox_deferred += out.deferred
        self.c.inbox_dropped += out.dropped
        self.c.plan_degraded += out.degraded
        self.c.upkeep_deferred += out.upkeep_waited
        memory, size = self._fit_state(memory)
        self.memory = memory
        rf, send_ops, send_cut = self._send(t, out.rf, self.budget.ops - out.ops)
        if out.cut or send_cut:
            self.c.ops_overruns += 1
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
            ops=out.ops + send_ops,
            state_bytes=size,
            plan=out.plan,
            rf_kinds=[kind for kind, _ in rf],
        )
        self.last_tick = t
        self.last_act = act
        return TickOutput(rf=rf, act=act, faults=faults)

    def _hear(self, t: int, obs: Observation) -> None:
        """Note whom this creature can hear at tick t, and decide what was waiting for it."""
        self._hears[t] = {link.sender: link.loss for link in obs.links}
        for old in [k for k in self._hears if k < t - LINK_TICKS]:
            del self._hears[old]
        waiting, self._undecided = self._undecided, []
        for msg in waiting:
            if msg.tick <= t:
                self._decide(msg)
            else:
                self._undecided.append(msg)

    def _fit_state(self, memory: Memory) -> tuple[Memory, int]:
        """Keep memory under the state budget by dropping the oldest memories, least needed first.

        Each trim pass is counted. A memory with nothing left to drop holds only counters, flags, the
        task and a help episode, and that is smaller than the least state budget a scenario may set
        (1024 bytes; a test holds it), so the memory kept always fits.
        """
        size = self._state_size(memory)
        if size <= self.budget.state_bytes:
            return memory, size
        self.c.state_overruns += 1
        waiting = len(memory.deferred)
        while size > self.budget.state_bytes:
            trimmed = trim_memory(memory)
            if trimmed is memory:
                break  # nothing left to drop: only a budget below the scenario minimum gets here
            memory = trimmed
            self.c.state_trims += 1
            size = self._state_size(memory)
        self.c.inbox_dropped += waiting - len(memory.deferred)
        return memory, size

    def _state_size(self, memory: Memory) -> int:
        """The encoded memory, less the run id each waiting message carries."""
        return len(encode(memory)) - self._run_bytes * len(memory.deferred)

    def _send(
        self, t: int, fresh: Sequence[RfMsg], ops: int | None = None
    ) -> tuple[list[tuple[str, bytes]], int, bool]:
        """The sending stage: the outbox then fresh, in order, within the RF byte budget and `ops` ops.

        Each frame costs its bytes / RF_BYTES_PER_OP ops (neither budget counts the run id). The first
        frame of a tick always goes, so the outbox drains whatever the brain spent; the rest wait for
        the next tick. Returns the frames, the ops they cost, and whether the ops ran out (a frame
        waited, or the first went over).
        """
        queue = self._outbox + list(fresh)
        self._outbox = []
        sent: list[tuple[str, bytes]] = []
        spent = 0
        spent_ops = 0
        ops_cut = False
        for i, msg in enumerate(queue):
            if msg.tick != t:
                msg = msgspec.structs.replace(msg, tick=t)  # the envelope says when it really went out
            data = encode(msg)
            if len(data) - self._run_bytes > self.budget.rf_bytes:
                # Can never fit a frame: drop it, but keep seqs contiguous with an empty chirp in its place.
                self.c.rf_overruns += 1
                msg = _placeholder(msg)
                data = encode(msg)
            size = len(data) - self._run_bytes
            cost = size // RF_BYTES_PER_OP
            over_bytes = spent + size > self.budget.rf_bytes
            over_ops = ops is not None and spent_ops + cost > ops
            ops_cut = ops_cut or over_ops
            if (over_bytes or over_ops) and sent:
                self._outbox = queue[i:]
                self.c.rf_deferred += len(self._outbox)
                if over_bytes:
                    self.c.rf_overruns += 1
                break
            spent += size
            spent_ops += cost
            sent.append((_kind(msg), data))
            self.rf_count += 1
            self.c.rf_sent += 1
            self.c.rf_bytes += len(data)
        return sent, spent_ops, ops_cut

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
    inbox_deferred: int = 0
    inbox_dropped: int = 0
    plan_degraded: int = 0
    upkeep_deferred: int = 0
    state_trims: int = 0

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
            self.inbox_deferred,
            self.inbox_dropped,
            self.plan_degraded,
            self.upkeep_deferred,
            self.state_trims,
        )
