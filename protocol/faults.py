"""RF fault decisions as pure functions of (seed, sender, incarnation, seq, receiver).

A decision never depends on arrival order or wall-clock time, so one seed gives one
fault schedule, and a checker can recompute what the injector must have decided.
"""

from __future__ import annotations

import hashlib
import struct
from typing import Annotated

from msgspec import Meta, Struct, field

__all__ = ["Decision", "FaultPlan", "Kill", "LinkFaults", "Partition", "cut_by_partition", "decide", "unit_draws"]

Probability = Annotated[float, Meta(ge=0.0, le=1.0)]
TickCount = Annotated[int, Meta(ge=0, le=1_000_000)]


class LinkFaults(Struct, frozen=True, forbid_unknown_fields=True):
    """Faults on every link for one message kind (or all kinds)."""

    loss: Probability = 0.0
    latency: tuple[Annotated[int, Meta(ge=1, le=1000)], Annotated[int, Meta(ge=1, le=1000)]] = (1, 1)
    dup: Probability = 0.0


class Partition(Struct, frozen=True, forbid_unknown_fields=True):
    """Groups that cannot hear each other for ticks start <= t < end.

    With oneway, only messages sent by the first group are cut: it is heard by nobody
    outside it, yet still hears the others.
    """

    start: TickCount
    end: TickCount
    groups: list[list[str]]
    oneway: bool = False


class Kill(Struct, frozen=True, forbid_unknown_fields=True):
    """SIGKILL a creature at a tick, optionally restart it later with a new incarnation."""

    creature: str
    tick: TickCount
    restart: TickCount | None = None


class FaultPlan(Struct, frozen=True, forbid_unknown_fields=True):
    """Every fault of a run: link faults (default and per kind), partitions, kills."""

    loss: Probability = 0.0
    latency: tuple[Annotated[int, Meta(ge=1, le=1000)], Annotated[int, Meta(ge=1, le=1000)]] = (1, 1)
    dup: Probability = 0.0
    kinds: dict[str, LinkFaults] = field(default_factory=dict)
    partitions: list[Partition] = field(default_factory=list)
    kills: list[Kill] = field(default_factory=list)

    def link(self, kind: str) -> LinkFaults:
        """The link faults that apply to one message kind."""
        override = self.kinds.get(kind)
        if override is not None:
            return override
        return LinkFaults(loss=self.loss, latency=self.latency, dup=self.dup)

    @property
    def last_fault_tick(self) -> int:
        """The last tick at which a scheduled partition or kill is still in force."""
        ticks = [p.end for p in self.partitions] + [k.restart or k.tick for k in self.kills]
        return max(ticks, default=0)

    @property
    def is_empty(self) -> bool:
        return (
            self.loss == 0.0
            and self.latency == (1, 1)
            and self.dup == 0.0
            and not self.kinds
            and not self.partitions
            and not self.kills
        )


class Decision(Struct, frozen=True):
    """What one receiver does with one message: the ticks it is delivered at (none: dropped)."""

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
    plan: FaultPlan, seed: int, kind: str, sender: str, inc: int, seq: int, receiver: str, sent_tick: int
) -> Decision:
    """The injector's decision for one message at one receiver."""
    if cut_by_partition(plan.partitions, sender, receiver, sent_tick):
        return Decision(due=(), cause="partition")
    link = plan.link(kind)
    u_loss, u_lat, u_dup, u_lat2 = unit_draws(seed, sender, inc, seq, receiver)
    if u_loss < link.loss:
        return Decision(due=(), cause="loss")
    lo, hi = link.latency
    first = sent_tick + _latency(lo, hi, u_lat)
    if u_dup < link.dup:
        return Decision(due=(first, sent_tick + _latency(lo, hi, u_lat2)), cause="duplicate")
    return Decision(due=(first,), cause="deliver")
