"""Checkers of the run itself: the lockstep (every named message in hand before acting) and the RF ledger."""

from __future__ import annotations

from coop_actors.audit.transcript import Transcript
from protocol.faults import decide
from protocol.messages import Link
from protocol.summary import Finding
from world_service.checkers import RfLedger
from world_service.frames import links_before

__all__ = ["check_ledger", "check_lockstep"]


def check_lockstep(tr: Transcript) -> list[Finding]:
    """lockstep: every message a tick's manifest names arrived before the tick was acted on (else: not reproducible)."""
    out: list[Finding] = []
    last: dict[tuple[str, int], int] = {}
    for act in tr.all_acts():
        key = (act.sender, act.inc)
        before = last.get(key, 0)
        last[key] = act.counters.rf_missing
        if act.counters.rf_missing > before:
            gone = act.counters.rf_missing - before
            out.append(
                Finding(
                    "lockstep",
                    act.tick,
                    f"{act.sender} acted on tick {act.tick} with {gone} message(s) of its manifest not in hand:"
                    " the run depends on the wall clock",
                    [act.sender],
                )
            )
    return out


class _Reach:
    """The radio's links at each tick, recomputed from the world's frames (the poses where ticks begin)."""

    def __init__(self, tr: Transcript) -> None:
        self.tr = tr
        self.radio = tr.plan.radio
        self.cache: dict[int, dict[str, list[Link]]] = {}

    def links(self, tick: int) -> dict[str, list[Link]]:
        if tick not in self.cache:
            self.cache[tick] = links_before(self.radio, self.tr.frames.get(tick - 1), self.tr.scenario)
        return self.cache[tick]

    def loss(self, sender: str, receiver: str, tick: int) -> float:
        if not self.radio.on:
            return 0.0
        return next((link.loss for link in self.links(tick).get(receiver, []) if link.sender == sender), 1.0)


def check_ledger(tr: Transcript) -> list[Finding]:
    """rf ledger: every receiver's injector decision and every delivery match a recomputation from the seed.

    With a radio range, the medium's loss on each link is recomputed from the world's frames too.
    """
    out: list[Finding] = []
    plan, seed = tr.plan, tr.seed
    reach = _Reach(tr)
    for d in tr.decisions:
        m = d.item.msg
        loss = reach.loss(m.sender, d.receiver, d.item.sent_tick)
        want = decide(plan, seed, d.item.kind, m.sender, m.inc, m.seq, d.receiver, d.item.sent_tick, loss)
        if list(want.due) != list(d.item.due):
            out.append(
                Finding(
                    "rf_ledger",
                    d.item.sent_tick,
                    f"{d.receiver} decided {m} due at {list(d.item.due)}; the seed says {list(want.due)}"
                    f" ({want.cause})",
                    [d.receiver],
                    [m],
                )
            )
    ledger = RfLedger(plan, seed, late_ok=tr.wall_clock)  # as the world's own ledger of a realtime run
    for msg in sorted(tr.rf, key=lambda m: m.tick):
        if plan.radio.on and msg.tick not in ledger.recent:
            ledger.on_links(msg.tick, reach.links(msg.tick))
        ledger.on_sent(msg.sender, msg.inc, msg.seq, str(type(msg).__struct_config__.tag), msg.tick)
    applied = {(name, t) for t, f in tr.frames.items() for name in f.acted}  # by the world, at their own tick
    for act in tr.all_acts():
        late = (act.sender, act.tick) not in applied
        ledger.on_act(act.sender, act.inc, act.tick, act.delivered, act.counters.rf_missing, late)
    _, violations = ledger.audit(tr.last_tick)
    out.extend(Finding("rf_ledger", v.tick, v.detail) for v in violations)
    return out
