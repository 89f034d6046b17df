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
from coop_actors.counts import Counts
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
    to: tuple[str, ...] = ()  # with a radio range: the creatures in range, the only ones the rf goes to
    hold: bool = False  # the loop stalled (a robot fault): act is not published now but after the stall
    late: Act | None = None  # the act a stall held, to publish before act: the world takes it as late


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
        self.c = Counts()
        self.scoped = plan.radio.on  # the bus carries a message only to those in range (see TickOutput.to)
        self.last_tick = 0
        self.last_act: Act | None = None
        self.stalled_until = 0  # a stalled loop (a robot fault) skips every tick before this one
        self._held: Act | None = None  # the act of the stalled tick, published when the stall ends
        # A replay of a wall-clock run: each tick's inbox is what the run handed over then (tick -> ids), taken
        # from every message heard, instead of what the injector made due; None in a live run.
        self.script: dict[int, list[MsgId]] | None = None
        self._heard: dict[MsgId, RfMsg] = {}
        # What the run id adds to each encoded message. It names the run on a shared bus, not anything a
        # creature knows or its radio would carry, so no budget counts it: were it counted, a run's
        # behaviour would depend on its id (a fleet's is longer than the in-process engine's).
        self._run_bytes = len(encode(persona.run)) - len(encode(""))
        # A creature without a space map stores none: the empty field's encoding is not state it keeps.
        self._no_map = len(encode({"nav": None})) - len(encode({}))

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
        self.c.rf_heard += 1
        if self.script is not None:
            self._heard[MsgId(msg.sender, msg.inc, msg.seq)] = msg
        if msg.tick > self.last_tick:
            # Sent in a tick this creature has not acted on: its links (the radio's range) and the fault plan
            # (an operator may change it live) come with that tick, so the decision waits for it. It loses
            # nothing: a message sent at t is due at t + 1 at the soonest.
            self._undecided.append(msg)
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

    def missing(self, tick: Tick, obs: Observation | None = None) -> int:
        """How many messages the tick's manifest (with a radio range: the observation's owed) names not heard yet."""
        return sum(self.unheard(tick, obs).values())

    def unheard(self, tick: Tick, obs: Observation | None = None) -> dict[str, int]:
        """Per sender incarnation (``name.inc``), the messages the tick's manifest names not heard yet.

        With a radio range a creature hears only what was sent where it could hear it: it waits for what its
        observation says it is owed, not for every sender's count in the public manifest.
        """
        if self.scoped and obs is not None:
            return self._unheard_owed(obs)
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

    def _unheard_owed(self, obs: Observation) -> dict[str, int]:
        if self.last_tick == 0:
            return {}  # a first tick: what was owed went out before this incarnation listened (see unheard)
        missing: dict[str, int] = {}
        for r in obs.owed:
            link = self.links.get((r.sender, r.inc))
            seqs = range(r.first, r.first + r.count)
            n = r.count if link is None else sum(1 for q in seqs if q >= link.contiguous and q not in link.ahead)
            if n > 0:
                key = f"{r.sender}.{r.inc}"
                missing[key] = missing.get(key, 0) + n
        return missing

    def _settle_owed(self, obs: Observation) -> None:
        """After acting: nothing up to what was owed is waited for again (the rest went where this one was not)."""
        for r in obs.owed:
            if len(self.links) < MAX_SEEN_SENDERS or (r.sender, r.inc) in self.links:
                self.links.setdefault((r.sender, r.inc), _Link()).skip_to(r.first + r.count)

    # ------------------------------------------------------------------ one tick

    def step(self, tick: Tick, obs: Observation, missing: int = 0) -> TickOutput:
        """Run the brain for tick (all messages due are in hand, or `missing` were given up on)."""
        t = tick.tick
        stall, obs = obs.stall, msgspec.structs.replace(obs, stall=0) if obs.stall else obs
        late, self._held = self._held, None
        self.c.rf_missing += missing
        if tick.faults is not None:
            self.plan = tick.faults  # changed live; a change only reaches forward, so the newest plan decides all
        to: tuple[str, ...] = ()
        if self.plan.radio.on:
            self._hear(t, obs)
            if self.scoped:
                self._settle_owed(obs)
                to = tuple(sorted(self._hears[t]))  # links are symmetric: whom it hears is who hears it
            obs = msgspec.structs.replace(obs, links=[], owed=[])  # the brain never learns who is near
        self._decide_waiting(t)
        inbox: list[RfMsg] = []
        delivered: list[MsgId] = []
        if self.script is not None:
            self._due.clear()  # the run's own schedule decides, not the injector's
            delivered = list(self.script.pop(t, []))
            inbox = [self._heard[m] for m in delivered if m in self._heard]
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
        if stall:
            # The loop stalls before it sends: what it would say waits in the outbox for its next tick.
            self._outbox.extend(out.rf)
            rf: list[tuple[str, bytes]] = []
            send_ops, send_cut = 0, False
        else:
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
        if stall:
            # Held, it is not repeated to a world that asks again: it reaches the world only after the stall.
            self._held, self.stalled_until, self.last_act = act, t + stall, None
            return TickOutput(rf=[], act=act, faults=faults, to=to, hold=True, late=late)
        return TickOutput(rf=rf, act=act, faults=faults, to=to, late=late)

    def stalled(self, t: int) -> bool:
        """Whether tick t falls in a stall of this loop (its shell skips it)."""
        return t < self.stalled_until

    def _hear(self, t: int, obs: Observation) -> None:
        """Note whom this creature can hear at tick t."""
        self._hears[t] = {link.sender: link.loss for link in obs.links}
        for old in [k for k in self._hears if k < t - LINK_TICKS]:
            del self._hears[old]

    def _decide_waiting(self, t: int) -> None:
        """Decide what was heard before its tick came, once that tick is here."""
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
        no_map = self._no_map if memory.nav is None else 0
        return len(encode(memory)) - self._run_bytes * len(memory.deferred) - no_map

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
