"""Run checkers (pure): safety every tick, and the RF ledger that audits the injector.

The ledger knows every RF message sent and every delivery each receiver reported, and
recomputes the injector's pure decision for each (message, receiver): a message must be
delivered exactly at each tick it was due, as often as it was due, and never when dropped.
"""

from __future__ import annotations

import bisect
import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from protocol.faults import FaultPlan, decide
from protocol.messages import Link, MsgId, Verdict
from protocol.radio import LINK_TICKS
from world_service.geometry import cc_radius, circle_inside_area, circle_overlaps_object, circles_overlap, near_pairs
from world_service.state import Body, WorldState

__all__ = ["SCALAR_PAIRS", "Late", "RfLedger", "Violation", "safety_violations"]

_Key = tuple[str, int, int, str, int]  # sender, inc, seq, receiver, tick


# One failed check (checker, tick, detail): the very struct the world publishes in its Verdicts.
Violation = Verdict


@dataclass(slots=True)
class _Sent:
    kind: str
    tick: int


@dataclass(frozen=True, slots=True)
class Late:
    """A copy a wall-clock run handed over after the tick it was owed at, and why the machine made it late."""

    msg: str  # sender.inc.seq
    receiver: str
    owed_at: int  # the tick it was due at, or the next tick the receiver acted on after that
    delivered_at: int | None  # None: the receiver acted no more (the run ended first) before it could have it
    gave_up_at: int  # the tick the receiver acted on without it, after waiting its RF deadline (0: it did not)
    skipped: int  # ticks between sending and owed_at that the receiver's loop did not act on (it lagged)
    sender_late: bool = False  # the sender's act (which counts it) did not reach the world in time: no tick named it

    @property
    def detail(self) -> str:
        lag = f"; its loop skipped {self.skipped} ticks" if self.skipped else ""
        if self.sender_late:
            why = "its sender's act of the tick it was sent in did not reach the world in time, so no tick named it"
        else:
            why = f"{self.receiver} acted on tick {self.gave_up_at} before it arrived (it waited its RF deadline)"
        if self.delivered_at is None:
            return (
                f"{self.msg} to {self.receiver}, owed at {self.owed_at}: it acted no more before the run ended; {why}"
            )
        late = self.delivered_at - self.owed_at
        return f"{self.msg} to {self.receiver} at {self.delivered_at}, {late} ticks late: {why}{lag}"


@dataclass(slots=True)
class RfLedger:
    """Everything needed to audit RF delivery after the run."""

    plan: FaultPlan
    seed: int
    sent: dict[tuple[str, int, int], _Sent] = field(default_factory=dict)
    delivered: dict[tuple[str, int], list[MsgId]] = field(default_factory=dict)  # (receiver, tick) -> ids
    acted: dict[str, list[tuple[int, int]]] = field(default_factory=dict)  # receiver -> [(tick, inc)]
    joined: dict[tuple[str, int], int] = field(default_factory=dict)  # (receiver, inc) -> first tick acted
    # The radio's range: the last ticks' links, and each sender's (whom it could reach) when it sent.
    recent: dict[int, dict[str, list[Link]]] = field(default_factory=dict)
    reach: dict[tuple[str, int], dict[str, float]] = field(default_factory=dict)
    late_ok: bool = False  # a wall-clock run: a copy delivered after its due tick may be late, not wrong
    gave_up: dict[tuple[str, int], int] = field(default_factory=dict)  # (receiver, tick) -> its rf_missing then
    lates: list[Late] = field(default_factory=list)  # what audit() found late, each with its cause
    on_time: set[tuple[str, int]] = field(default_factory=set)  # (creature, tick) of acts applied at their tick

    def on_links(self, tick: int, links: dict[str, list[Link]]) -> None:
        """Whom each creature can hear at a tick (links are symmetric: also whom each one reaches)."""
        if self.plan.radio.on:
            self.recent[tick] = links
            for old in [t for t in self.recent if t < tick - LINK_TICKS]:
                del self.recent[old]

    def on_sent(self, sender: str, inc: int, seq: int, kind: str, tick: int) -> None:
        self.sent[(sender, inc, seq)] = _Sent(kind, tick)
        if self.plan.radio.on and (sender, tick) not in self.reach:
            row = self.recent.get(tick, {}).get(sender, [])
            self.reach[(sender, tick)] = {link.sender: link.loss for link in row}

    def range_loss(self, sender: str, receiver: str, tick: int) -> float:
        """The medium's loss from sender to receiver for a message sent at tick (0 when the radio has no range)."""
        if not self.plan.radio.on:
            return 0.0
        return self.reach.get((sender, tick), {}).get(receiver, 1.0)

    def on_act(
        self, receiver: str, inc: int, tick: int, delivered: list[MsgId], rf_missing: int = 0, late: bool = False
    ) -> None:
        """A receiver acted on tick; rf_missing is its counter then (messages it gave up waiting for, so far).

        late: the act was not applied at its tick (it reached the world after that tick's step, in a wall-clock run).
        """
        self.acted.setdefault(receiver, []).append((tick, inc))
        if not late:
            self.on_time.add((receiver, tick))
        if rf_missing:
            self.gave_up[(receiver, tick)] = rf_missing
        self.joined[(receiver, inc)] = min(tick, self.joined.get((receiver, inc), tick))  # late acts come out of order
        if delivered:
            self.delivered[(receiver, tick)] = list(delivered)

    def _why_late(
        self, sender: str, sent: int, receiver: str, owed: int, gave_up: dict[str, list[int]]
    ) -> tuple[list[int], bool]:
        """What made a copy late, if the machine did: the ticks (sent, owed] its receiver acted on without some
        message it waited for, and whether its sender's act of the send tick missed its tick (then no manifest
        named it in time). With neither the runtime held a copy it had and did not hand it over."""
        return [t for t in gave_up.get(receiver, []) if sent < t <= owed], (sender, sent) not in self.on_time

    def _gave_up_ticks(self) -> dict[str, list[int]]:
        """Per receiver, the ticks it acted on without a message it waited for (its rf_missing grew there)."""
        out: dict[str, list[int]] = {}
        for receiver, acts in self.acted.items():
            before: dict[int, int] = {}  # incarnation -> its counter at the act before (a restart starts at 0)
            for tick, inc in sorted(acts):
                n = self.gave_up.get((receiver, tick), 0)
                if n > before.get(inc, 0):
                    out.setdefault(receiver, []).append(tick)
                before[inc] = max(n, before.get(inc, 0))
        return out

    def audit(self, last_tick: int) -> tuple[int, list[Violation]]:
        """Check every (message, receiver) pair; returns how many were checked and what failed."""
        violations: list[Violation] = []
        got: Counter[tuple[str, int, int, str, int]] = Counter()
        for (receiver, tick), ids in self.delivered.items():
            for mid in ids:
                got[(mid.sender, mid.inc, mid.seq, receiver, tick)] += 1
        acted_at = {r: dict(ticks) for r, ticks in self.acted.items()}
        acted_order = {r: sorted(ticks) for r, ticks in acted_at.items()}
        checked = 0
        expected: Counter[tuple[str, int, int, str, int]] = Counter()
        for (sender, inc, seq), s in sorted(self.sent.items()):
            for receiver, ticks in acted_at.items():
                if receiver == sender:
                    continue
                loss = self.range_loss(sender, receiver, s.tick)
                d = decide(self.plan, self.seed, s.kind, sender, inc, seq, receiver, s.tick, loss)
                for due in d.due:
                    if due > last_tick:
                        continue
                    # On a wall clock a receiver may skip the due tick (it acts on the newest): the message
                    # is then handed over at the next tick it acts on.
                    at = due if due in ticks else _next_after(acted_order[receiver], due)
                    r_inc = ticks.get(at) if at is not None else None
                    # Only audit receivers that acted in an incarnation already listening when it went out.
                    if r_inc is None or at is None or self.joined.get((receiver, r_inc), 10**9) > s.tick:
                        continue
                    expected[(sender, inc, seq, receiver, at)] += 1
                checked += 1
        self.lates = []
        gave_up = self._gave_up_ticks() if self.late_ok else {}
        if self.late_ok:
            for (sender, inc, seq, receiver, at), owed in _late_matches(expected, got):
                expected[(sender, inc, seq, receiver, at)] += 1  # the late copy counts as the one owed
                expected[(sender, inc, seq, receiver, owed)] -= 1
                s = self.sent[(sender, inc, seq)]
                waited, sender_late = self._why_late(sender, s.tick, receiver, owed, gave_up)
                name = f"{sender}.{inc}.{seq}"
                if not waited and not sender_late:
                    violations.append(
                        Violation(
                            "rf_delivery",
                            at,
                            f"{name} delivered to {receiver} at {at}, {at - owed} ticks after it was owed at {owed},"
                            f" though {receiver} gave up waiting for nothing since it was sent at {s.tick}"
                            f" and its sender's act of that tick was on time",
                        )
                    )
                    continue
                ticks = acted_at[receiver]
                skipped = sum(1 for t in range(s.tick + 1, owed) if t not in ticks)
                self.lates.append(Late(name, receiver, owed, at, waited[-1] if waited else 0, skipped, sender_late))
        for key, n in expected.items():
            have = got.get(key, 0)
            if have != n and n > 0:
                sender, inc, seq, receiver, due = key
                if self.late_ok and have == 0 and _next_after(acted_order[receiver], due) is None:
                    # Owed at the receiver's last act: on a wall clock it may have come just after it.
                    waited, sender_late = self._why_late(
                        sender, self.sent[(sender, inc, seq)].tick, receiver, due, gave_up
                    )
                    if waited or sender_late:
                        label = f"{sender}.{inc}.{seq}"
                        self.lates.append(Late(label, receiver, due, None, waited[-1] if waited else 0, 0, sender_late))
                        continue
                what = "never delivered" if have == 0 else f"delivered {have} times, due {n}"
                violations.append(Violation("rf_delivery", due, f"{sender}.{inc}.{seq} to {receiver}: {what}"))
        for key in got:
            if key not in expected:
                sender, inc, seq, receiver, tick = key
                if (sender, inc, seq) not in self.sent:
                    violations.append(
                        Violation(
                            "rf_delivery", tick, f"{sender}.{inc}.{seq} delivered to {receiver} but never seen sent"
                        )
                    )
                    continue
                s = self.sent[(sender, inc, seq)]
                loss = self.range_loss(sender, receiver, s.tick)
                d = decide(self.plan, self.seed, s.kind, sender, inc, seq, receiver, s.tick, loss)
                r_inc = acted_at[receiver].get(tick, 0)  # every delivery comes with an act
                if (
                    self.late_ok
                    and not d.dropped
                    and tick >= min(d.due)
                    and self.joined.get((receiver, r_inc), 0) > s.tick
                ):
                    # On a wall clock a new incarnation listens some ticks before its first act: a message sent
                    # in between may or may not reach it (so it is not owed one), and one that does is not wrong.
                    continue
                why = f"dropped by the injector ({d.cause})" if d.dropped else f"due at {list(d.due)}"
                violations.append(
                    Violation("rf_delivery", tick, f"{sender}.{inc}.{seq} delivered to {receiver} at {tick} but {why}")
                )
        violations.sort(key=lambda v: (v.tick, v.detail))
        return checked, violations


def _late_matches(expected: Counter[_Key], got: Counter[_Key]) -> list[tuple[_Key, int]]:
    """Match each copy delivered after its due tick to the earliest copy due before it and not delivered then.

    On a wall clock a receiver acts when the period is up, not when the message is in: a copy may come a
    tick or more late, and the creature counts it (rf_late). Returns each late copy's key (at the tick it
    was delivered) with the tick it was owed at.
    """
    wanted: dict[tuple[str, int, int, str], list[int]] = {}  # (message, receiver) -> ticks due, not delivered then
    for (sender, inc, seq, receiver, t), n in expected.items():
        wanted.setdefault((sender, inc, seq, receiver), []).extend(
            [t] * max(0, n - got.get((sender, inc, seq, receiver, t), 0))
        )
    matches: list[tuple[_Key, int]] = []
    for (sender, inc, seq, receiver, t), n in sorted(got.items()):
        pair = (sender, inc, seq, receiver)
        extra = n - expected.get((sender, inc, seq, receiver, t), 0)
        due = sorted(wanted.get(pair, []))
        while extra > 0 and due and due[0] < t:
            matches.append(((sender, inc, seq, receiver, t), due.pop(0)))
            extra -= 1
        wanted[pair] = due
    return matches


def _next_after(ticks: list[int], t: int) -> int | None:
    i = bisect.bisect_right(ticks, t)
    return ticks[i] if i < len(ticks) else None


SCALAR_PAIRS = 128
"""Up to this many pairs to test (body-body and body-object), plain Python beats numpy's cost per call."""


def safety_violations(state: WorldState) -> list[Violation]:
    """Invariants of one world state: one holder per object (the exclusive rule), no overlap, nothing outside."""
    out: list[Violation] = []
    t = state.tick
    holders: dict[str, list[str]] = {}
    for b in state.bodies:
        if b.holding is not None:
            holders.setdefault(b.holding, []).append(b.name)
    for objname, who in holders.items():
        if len(who) > 1 and state.grasp == "exclusive":  # the paper's rule lets several latch on
            out.append(Violation("one_holder", t, f"{objname} held by {', '.join(sorted(who))}"))
    alive = [b for b in state.bodies if b.alive]
    if not alive:
        return out
    n = len(alive)
    if n * (n - 1) // 2 + n * len(state.objects) <= SCALAR_PAIRS:
        return out + _scalar_violations(state, alive)
    return out + _vector_violations(state, alive)


def _scalar_violations(state: WorldState, alive: list[Body]) -> list[Violation]:
    """The same violations as _vector_violations, in the same order, with plain arithmetic."""
    out: list[Violation] = []
    t, hypot = state.tick, math.hypot
    for a in alive:
        if hypot(a.x, a.y) + a.radius > state.radius and not circle_inside_area(a.x, a.y, a.radius, state.radius):
            out.append(Violation("inside_area", t, f"{a.name} at ({a.x:.1f}, {a.y:.1f}) leaves the work area"))
    for i, a in enumerate(alive):
        for b in alive[i + 1 :]:
            if hypot(a.x - b.x, a.y - b.y) < a.radius + b.radius and circles_overlap(
                a.x, a.y, a.radius, b.x, b.y, b.radius
            ):
                out.append(Violation("no_overlap", t, f"{a.name} and {b.name} interpenetrate"))
    occ = [cc_radius(o) for o in state.objects]
    for a in alive:
        for o, rho in zip(state.objects, occ, strict=True):
            if (
                hypot(a.x - o.x, a.y - o.y) < a.radius + rho
                and o.held_by != a.name
                and circle_overlaps_object(a.x, a.y, a.radius, o)
            ):
                out.append(Violation("no_overlap", t, f"{a.name} interpenetrates {o.name}"))
    return out


def _vector_violations(state: WorldState, alive: list[Body]) -> list[Violation]:
    """Overlaps and strays of many bodies: vectorised prefilters, exact tests after."""
    out: list[Violation] = []
    t = state.tick
    xy = np.array([(b.x, b.y) for b in alive])
    r = np.array([b.radius for b in alive])
    for i in np.nonzero(np.hypot(xy[:, 0], xy[:, 1]) + r > state.radius)[0].tolist():
        a = alive[i]
        if not circle_inside_area(a.x, a.y, a.radius, state.radius):
            out.append(Violation("inside_area", t, f"{a.name} at ({a.x:.1f}, {a.y:.1f}) leaves the work area"))
    ii, jj = near_pairs(xy, 2.0 * float(r.max()))
    close = np.nonzero(np.hypot(*(xy[ii] - xy[jj]).T) < r[ii] + r[jj])[0]
    for i, j in zip(ii[close].tolist(), jj[close].tolist(), strict=True):
        a, b = alive[i], alive[j]
        if circles_overlap(a.x, a.y, a.radius, b.x, b.y, b.radius):
            out.append(Violation("no_overlap", t, f"{a.name} and {b.name} interpenetrate"))
    if state.objects:
        oxy = np.array([(o.x, o.y) for o in state.objects])
        occ = np.array([cc_radius(o) for o in state.objects])
        d = np.hypot(xy[:, None, 0] - oxy[None, :, 0], xy[:, None, 1] - oxy[None, :, 1])
        for i, k in zip(*np.nonzero(d < r[:, None] + occ[None, :]), strict=True):
            a, o = alive[int(i)], state.objects[int(k)]
            if o.held_by != a.name and circle_overlaps_object(a.x, a.y, a.radius, o):
                out.append(Violation("no_overlap", t, f"{a.name} interpenetrates {o.name}"))
    return out
