"""RF fault decisions as pure functions of (seed, sender, incarnation, seq, receiver).

A decision never depends on arrival order or wall-clock time, so one seed gives one
fault schedule, and a checker can recompute what the injector must have decided.
"""

from __future__ import annotations

import hashlib
import struct
from typing import Annotated, get_args

import msgspec
from msgspec import Meta, Struct, field

from protocol.radio import Radio
from protocol.rf import RfMsg
from protocol.robot import RobotPlan

__all__ = [
    "MAX_LATENCY",
    "REORDER_HOLD",
    "RF_KINDS",
    "Decision",
    "FaultPlan",
    "Kill",
    "LinkFaults",
    "LinkPhase",
    "Partition",
    "cut_by_partition",
    "decide",
    "healed",
    "range_draw",
    "reorder_draws",
    "unit_draws",
    "with_link_phase",
    "with_partition",
]

Probability = Annotated[float, Meta(ge=0.0, le=1.0)]
TickCount = Annotated[int, Meta(ge=0, le=1_000_000)]
MAX_LATENCY = 1000  # ticks
Latency = tuple[Annotated[int, Meta(ge=1, le=MAX_LATENCY)], Annotated[int, Meta(ge=1, le=MAX_LATENCY)]]

# The message kinds a per-kind override may name: the tags of the RF union, read off it so they are written once.
RF_KINDS: tuple[str, ...] = tuple(str(t.__struct_config__.tag) for t in get_args(RfMsg))

# Most extra ticks a reordered message is held back (it is held 1..REORDER_HOLD, drawn from the hash). One
# tick already lets what its sender sent in the same tick overtake it (deliveries due at one tick go in seq
# order); four let the sender's next three ticks overtake it too, which covers a help exchange (claim, confirm,
# progress go out on consecutive ticks). The bound keeps reordering from passing for loss: a locate hop held
# back on both legs at latency 1 answers within 2 * (1 + 4) = 10 ticks, under the brain's HOP_TIMEOUT of 12.
REORDER_HOLD = 4


class LinkFaults(Struct, frozen=True, forbid_unknown_fields=True):
    """Faults on every link for one message kind (or all kinds)."""

    loss: Probability = 0.0
    latency: Latency = (1, 1)
    dup: Probability = 0.0
    reorder: Probability = 0.0


class Partition(Struct, frozen=True, forbid_unknown_fields=True):
    """Groups that cannot hear each other for ticks start <= t < end.

    With oneway, only messages sent by the first group are cut: it is heard by nobody
    outside it, yet still hears the others.
    """

    start: TickCount
    end: TickCount
    groups: list[list[str]]
    oneway: bool = False


class LinkPhase(Struct, frozen=True, forbid_unknown_fields=True):
    """Link faults for every kind from tick start on, in place of the plan's own (until a later phase).

    An operator's live change becomes one: it starts at the tick being opened, so it never alters a
    decision about a message sent before it, and the newest plan decides every message of the run.
    """

    start: TickCount
    loss: Probability = 0.0
    latency: Latency = (1, 1)
    dup: Probability = 0.0
    reorder: Probability = 0.0


class Kill(Struct, frozen=True, forbid_unknown_fields=True):
    """SIGKILL a creature at a tick, optionally restart it later with a new incarnation."""

    creature: str
    tick: TickCount
    restart: TickCount | None = None


def _either(a: float, b: float) -> float:
    """The probability that one of two independent events happens (exactly a when b is 0, and b when a is)."""
    if b == 0.0:
        return a
    if a == 0.0:
        return b
    return 1.0 - (1.0 - a) * (1.0 - b)


class FaultPlan(Struct, frozen=True, forbid_unknown_fields=True):
    """Every fault of a run: link faults (default and per kind), partitions, kills."""

    loss: Probability = 0.0
    latency: Latency = (1, 1)
    dup: Probability = 0.0
    kinds: dict[str, LinkFaults] = field(default_factory=dict)
    partitions: list[Partition] = field(default_factory=list)
    kills: list[Kill] = field(default_factory=list)
    reorder: Probability = 0.0
    radio: Radio = Radio()  # the medium's range (off by default: every creature hears every other)
    phases: list[LinkPhase] = field(default_factory=list)  # in start order; live changes append to it
    robot: RobotPlan = RobotPlan()  # faults of the creatures' own hardware (protocol.robot), decided by the world

    def link(self, kind: str, tick: int = 0) -> LinkFaults:
        """The link faults of one message kind sent at tick: the plan's own (or its phase's), plus the kind's override.

        An override adds to the plan's faults and never takes any away. Loss, duplication and reordering
        are independent draws, so a kind's probability a and the plan's b combine as 1 - (1 - a)(1 - b).
        Latency ranges take the slower end of each: (max(lo, lo'), max(hi, hi')), so a kind's range reads
        as written (``help_req:latency=5..10`` gives 5..10 under a faster plan) and is never faster than the
        plan's. The defaults (0 and 1..1) change nothing: a kind without an override, or with an all-default
        one, gets exactly the plan's own faults.
        """
        plan = LinkFaults(loss=self.loss, latency=self.latency, dup=self.dup, reorder=self.reorder)
        for phase in reversed(self.phases):
            if phase.start <= tick:
                plan = LinkFaults(loss=phase.loss, latency=phase.latency, dup=phase.dup, reorder=phase.reorder)
                break
        extra = self.kinds.get(kind)
        if extra is None:
            return plan
        return LinkFaults(
            loss=_either(plan.loss, extra.loss),
            latency=(max(plan.latency[0], extra.latency[0]), max(plan.latency[1], extra.latency[1])),
            dup=_either(plan.dup, extra.dup),
            reorder=_either(plan.reorder, extra.reorder),
        )

    @property
    def last_fault_tick(self) -> int:
        """The last tick at which a scheduled partition or kill is still in force."""
        ticks = [p.end for p in self.partitions] + [k.restart or k.tick for k in self.kills]
        ticks += [p.start for p in self.phases]
        return max(ticks, default=0)

    @property
    def is_empty(self) -> bool:
        return (
            self.loss == 0.0
            and self.latency == (1, 1)
            and self.dup == 0.0
            and self.reorder == 0.0
            and not self.kinds
            and not self.partitions
            and not self.kills
            and not self.radio.on
            and not self.phases
            and self.robot.is_empty
        )


class Decision(Struct, frozen=True):
    """What one receiver does with one message: the ticks it is delivered at (none: dropped).

    cause: ``partition``, ``out_of_range``, ``range_loss`` or ``loss`` (dropped), ``deliver`` (once, on
    time), ``duplicate`` (twice), ``reorder`` (once, held back so that later messages from its sender can
    overtake it) or ``duplicate+reorder`` (twice, both copies held back).
    """

    due: tuple[int, ...]
    cause: str

    @property
    def dropped(self) -> bool:
        return not self.due


_U32 = float(2**32)


def unit_draws(seed: int, sender: str, inc: int, seq: int, receiver: str) -> tuple[float, float, float, float]:
    """Four independent uniforms in [0, 1) from the hash of the message and receiver."""
    h = hashlib.blake2b(f"{seed}|{sender}|{inc}|{seq}|{receiver}".encode(), digest_size=16).digest()
    a, b, c, d = struct.unpack("<4I", h)
    return a / _U32, b / _U32, c / _U32, d / _U32


def reorder_draws(seed: int, sender: str, inc: int, seq: int, receiver: str) -> tuple[float, float]:
    """Two more uniforms in [0, 1), whether to hold the message back and for how long, from a second hash.

    A hash of its own (the key ends in ``|reorder``) leaves unit_draws as it was, so a plan without
    reordering decides exactly what it decided before reordering existed.
    """
    h = hashlib.blake2b(f"{seed}|{sender}|{inc}|{seq}|{receiver}|reorder".encode(), digest_size=8).digest()
    a, b = struct.unpack("<2I", h)
    return a / _U32, b / _U32


def range_draw(seed: int, sender: str, inc: int, seq: int, receiver: str) -> float:
    """One more uniform in [0, 1), whether the medium's range loses the message, from a hash of its own."""
    h = hashlib.blake2b(f"{seed}|{sender}|{inc}|{seq}|{receiver}|range".encode(), digest_size=4).digest()
    (value,) = struct.unpack("<I", h)
    return float(value) / _U32


def cut_by_partition(partitions: list[Partition], sender: str, receiver: str, tick: int) -> bool:
    """True when a partition in force at tick keeps receiver from hearing sender."""
    for p in partitions:
        if not (p.start <= tick < p.end):
            continue
        gs = gr = -1
        for i, group in enumerate(p.groups):
            if sender in group:
                gs = i
            if receiver in group:
                gr = i
        if gs < 0 or gr < 0 or gs == gr:
            continue
        if p.oneway and gs != 0:
            continue
        return True
    return False


def _latency(lo: int, hi: int, u: float) -> int:
    return lo + min(hi - lo, int(u * (hi - lo + 1)))


def decide(
    plan: FaultPlan,
    seed: int,
    kind: str,
    sender: str,
    inc: int,
    seq: int,
    receiver: str,
    sent_tick: int,
    range_loss: float = 0.0,
) -> Decision:
    """The injector's decision for one message at one receiver.

    range_loss is the medium's loss between the two at the send tick (protocol.radio): 1 drops the
    message as out of range, a fraction is one more draw, from a hash of its own. A reordered message
    is held back 1..REORDER_HOLD extra ticks (every copy of it alike), so what its sender sends after it
    can arrive first. The reorder draws are made only when the link reorders.
    """
    if cut_by_partition(plan.partitions, sender, receiver, sent_tick):
        return Decision(due=(), cause="partition")
    if range_loss >= 1.0:
        return Decision(due=(), cause="out_of_range")
    if range_loss > 0.0 and range_draw(seed, sender, inc, seq, receiver) < range_loss:
        return Decision(due=(), cause="range_loss")
    link = plan.link(kind, sent_tick)
    u_loss, u_lat, u_dup, u_lat2 = unit_draws(seed, sender, inc, seq, receiver)
    if u_loss < link.loss:
        return Decision(due=(), cause="loss")
    lo, hi = link.latency
    first = sent_tick + _latency(lo, hi, u_lat)
    if u_dup < link.dup:
        due: tuple[int, ...] = (first, sent_tick + _latency(lo, hi, u_lat2))
        cause = "duplicate"
    else:
        due, cause = (first,), "deliver"
    if link.reorder > 0.0:
        u_reorder, u_hold = reorder_draws(seed, sender, inc, seq, receiver)
        if u_reorder < link.reorder:
            hold = 1 + min(REORDER_HOLD - 1, int(u_hold * REORDER_HOLD))
            due = tuple(t + hold for t in due)
            cause = "reorder" if cause == "deliver" else "duplicate+reorder"
    return Decision(due=due, cause=cause)


# ---------------------------------------------------------------- live changes (each only reaches forward)


def with_link_phase(plan: FaultPlan, phase: LinkPhase) -> FaultPlan:
    """The plan with link faults changed from phase.start on (a phase already starting there is replaced)."""
    kept = [p for p in plan.phases if p.start < phase.start]
    return msgspec.structs.replace(plan, phases=[*kept, phase])


def with_partition(plan: FaultPlan, partition: Partition) -> FaultPlan:
    """The plan with one more partition."""
    return msgspec.structs.replace(plan, partitions=[*plan.partitions, partition])


def healed(plan: FaultPlan, tick: int) -> FaultPlan:
    """The plan with every partition in force at tick ended there (scheduled later ones are kept)."""
    parts = [msgspec.structs.replace(p, end=tick) if p.start <= tick < p.end else p for p in plan.partitions]
    return msgspec.structs.replace(plan, partitions=parts)
