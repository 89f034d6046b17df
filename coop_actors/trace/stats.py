"""Counts a trace is summarised by: per topic and sender, per link and cause, and each incarnation's last counters."""

from __future__ import annotations

from collections.abc import Iterable

import msgspec
from msgspec import Struct

from protocol.messages import Act, Counters, FaultDecisions, Msg, RunEnd, WorldFrame

__all__ = ["DELIVERED", "DROPPED", "REORDERED", "LastCounters", "TraceStats", "link_name"]

# The injector's decision causes (protocol.faults.Decision): dropped ones, delivered ones, and the
# delivered ones that were held back so that later messages from their sender could overtake them.
DROPPED = ("loss", "partition", "out_of_range", "range_loss")
REORDERED = ("reorder", "duplicate+reorder")
DELIVERED = ("deliver", "duplicate", *REORDERED)


def link_name(sender: str, receiver: str) -> str:
    """How a link is named in counts: ``sender->receiver``."""
    return f"{sender}->{receiver}"


class LastCounters(Struct):
    """The counters of the newest act of one incarnation."""

    tick: int
    counters: Counters


class TraceStats(Struct):
    """Everything `coop trace info` prints that needs a pass over the messages."""

    counts: dict[str, dict[str, int]] = {}  # topic -> sender -> messages
    links: dict[str, dict[str, int]] = {}  # "s->r" -> decision cause -> items
    kinds: dict[str, dict[str, int]] = {}  # message kind -> decision cause -> items
    last: dict[str, LastCounters] = {}  # "sender.inc" -> counters of its newest act
    frames: int = 0
    ticks: int = 0
    outcome: str = ""
    messages: int = 0

    def add(self, topic: str, msg: Msg) -> None:
        """Count one decoded message."""
        self.count(topic, msg.sender)
        if isinstance(msg, FaultDecisions):
            self.add_faults(msg)
        elif isinstance(msg, Act):
            self.add_counters(msg.sender, msg.inc, msg.tick, msg.counters)
        elif isinstance(msg, WorldFrame):
            self.add_frame(msg.tick)
        elif isinstance(msg, RunEnd):
            self.outcome = msg.outcome

    def count(self, topic: str, sender: str) -> None:
        self.messages += 1
        per = self.counts.get(topic)
        if per is None:
            per = self.counts[topic] = {}
        per[sender] = per.get(sender, 0) + 1

    def add_frame(self, tick: int) -> None:
        self.frames += 1
        self.ticks = max(self.ticks, tick)

    def add_faults(self, msg: FaultDecisions) -> None:
        self.add_decisions(msg.receiver, ((i.msg.sender, i.kind, i.cause) for i in msg.items))

    def add_decisions(self, receiver: str, items: Iterable[tuple[str, str, str]]) -> None:
        """Count (sender, kind, cause) decisions made at one receiver."""
        tally: dict[tuple[str, str, str, str], int] = {}
        for sender, kind, cause in items:
            key = (sender, receiver, kind, cause)
            tally[key] = tally.get(key, 0) + 1
        self.add_tally(tally)

    def add_tally(self, tally: dict[tuple[str, str, str, str], int]) -> None:
        """Fold (sender, receiver, kind, cause) -> count into the per-link and per-kind counts."""
        links, kinds = self.links, self.kinds
        for (sender, receiver, kind, cause), n in tally.items():
            per = links.setdefault(f"{sender}->{receiver}", {})
            per[cause] = per.get(cause, 0) + n
            perk = kinds.setdefault(kind, {})
            perk[cause] = perk.get(cause, 0) + n

    def add_counters(self, sender: str, inc: int, tick: int, counters: Counters) -> None:
        key = f"{sender}.{inc}"
        old = self.last.get(key)
        if old is None or tick >= old.tick:
            self.last[key] = LastCounters(tick, counters)

    def encode(self) -> str:
        return msgspec.json.encode(self).decode()

    @staticmethod
    def decode(text: str) -> TraceStats:
        return msgspec.json.decode(text, type=TraceStats)
