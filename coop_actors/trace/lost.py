"""`coop trace lost`: what some receiver never got, which decision dropped it, and requests left unanswered."""

from __future__ import annotations

from collections.abc import Callable
from operator import itemgetter
from typing import Any

import msgspec

from coop_actors.trace.channels import tag_of
from coop_actors.trace.load import ActCounters, acts, fault_messages, frames, msg_id, rf_messages, run_meta
from coop_actors.trace.medium import out_of_range
from coop_actors.trace.reader import TraceReader
from coop_actors.trace.rows import Row, addressee, describe_rf
from coop_actors.trace.stats import LastCounters, TraceStats
from protocol.faults import FaultPlan, decide
from protocol.messages import Bye, HelpClaim, HelpRequest, LocateReply, LocateRequest, RfMsg
from protocol.scenario import parse_scenario
from world_service.frames import links_before

__all__ = ["lost"]


PENDING_TICKS = 12  # a locate hop's time to answer (the audit's HOP_TIMEOUT and one tick): later ones may be pending


def _last_counters(reader: TraceReader) -> dict[str, LastCounters]:
    st = reader.stats() if reader.complete else None
    if st is not None and st.last:
        return st.last
    scan = TraceStats()
    for _t, a in acts(reader, ActCounters):
        scan.add_counters(a.sender, a.inc, a.tick, a.counters)
    return scan.last


def lost(reader: TraceReader, kind: str | None = None, every: bool = False) -> dict[str, Any]:
    """Messages some receiver never got (with the decision that dropped them) and requests left unanswered."""
    # Every drop is counted; rows list drops at the creature a message was for and of broadcasts but chirps,
    # unless `every` (or a kind) asks for all: a lossy 50-creature run drops hundreds of thousands of overheard copies.
    meta = run_meta(reader)
    rf: dict[str, RfMsg] = {}
    for _t, m in rf_messages(reader):
        rf.setdefault(msg_id(m), m)
    last = _last_counters(reader)
    late = _late_candidates(rf, last, _bye_counters(reader))
    requests = {i for i, m in rf.items() if isinstance(m, LocateRequest | HelpRequest)}
    listed: list[Row] = []
    append = listed.append
    per_inc: dict[str, int] = {}
    tally: dict[tuple[str, str, str], int] = {}  # (kind, cause, receiver) -> drops
    dropped_at: dict[str, list[str]] = {}
    late_decided: set[tuple[str, str]] = set()
    everything = every or kind is not None
    ranged = bool(meta.scenario_data) and meta.faults.radio.on
    decided: set[tuple[str, str]] = set()  # (receiver, message) pairs an injector decided, with a range only
    for _t, fd in fault_messages(reader):
        key = f"{fd.receiver}.{fd.inc}"
        cands = late.get(key)
        r = fd.receiver
        n = 0
        for (sender, inc, seq), k, sent_tick, due, cause in fd.items:
            if cands is not None and sent_tick >= cands[0]:
                late_decided.add((key, f"{sender}.{inc}.{seq}"))
            if ranged:
                decided.add((r, f"{sender}.{inc}.{seq}"))
            if due:
                continue
            n += 1
            if kind is not None and k != kind:
                continue
            t3 = (k, cause, r)
            tally[t3] = tally.get(t3, 0) + 1
            ident = f"{sender}.{inc}.{seq}"
            what = rf.get(ident)
            to = addressee(what) if what is not None else None
            if ident in requests:
                dropped_at.setdefault(ident, []).append(f"{r}:{cause}")
            # Overheard messages (addressed to another creature) and chirps are counted but listed only on request.
            if everything or (to == r if to is not None else k != "chirp"):
                append(
                    {
                        "tick": fd.tick,
                        "msg": ident,
                        "kind": k,
                        "sender": sender,
                        "receiver": r,
                        "sent_tick": sent_tick,
                        "cause": cause,
                        "addressed": to is None or to == r,
                        "to": to,
                    }
                )
        if n:
            per_inc[key] = per_inc.get(key, 0) + n
    for m, r in out_of_range(reader, meta, rf):
        # The medium's range: never carried to r, so no injector decided it (with decided pairs of older traces).
        ident = msg_id(m)
        k = tag_of(type(m))
        if (kind is not None and k != kind) or (r, ident) in decided:
            continue
        t3 = (k, "out_of_range", r)
        tally[t3] = tally.get(t3, 0) + 1
        to = addressee(m)
        if ident in requests:
            dropped_at.setdefault(ident, []).append(f"{r}:out_of_range")
        if everything or (to == r if to is not None else k != "chirp"):
            row = {"tick": m.tick, "msg": ident, "kind": k, "sender": m.sender, "receiver": r, "sent_tick": m.tick}
            append({**row, "cause": "out_of_range", "addressed": to is None or to == r, "to": to})
    listed.sort(key=itemgetter("sent_tick"))  # stable: file order within a tick
    # In a cut file, a request of the last ticks read may be answered after the cut: pending, not unanswered.
    end = reader.cut_at if reader.cut_at is not None else None
    asked = _unanswered(rf, dropped_at, kind)
    unanswered = [r for r in asked if end is None or r["tick"] <= end - PENDING_TICKS]
    return {
        "run": meta.run_id,
        "kind": kind,
        "complete": reader.complete,
        "every": everything,
        "dropped": listed,
        "unanswered": unanswered,
        "pending": len(asked) - len(unanswered),
        "counts": _counts(tally, len(listed), unanswered),
        "check": _check(meta, rf, last, late, per_inc, late_decided, reader),
    }


def _unanswered(rf: dict[str, RfMsg], drops: dict[str, list[str]], kind: str | None) -> list[Row]:
    answered = {str(m.cause) for m in rf.values() if isinstance(m, LocateReply | HelpClaim)}
    out: list[Row] = []
    for ident, m in rf.items():
        if not isinstance(m, LocateRequest | HelpRequest) or ident in answered:
            continue
        k = tag_of(type(m))
        if kind is not None and k != kind:
            continue
        why = drops.get(ident, [])
        out.append(
            {
                "tick": m.tick,
                "msg": ident,
                "kind": k,
                "sender": m.sender,
                "to": addressee(m),
                "dropped_at": why,
                "text": describe_rf(m),
            }
        )
    out.sort(key=lambda r: (r["tick"], r["msg"]))
    return out


def _counts(tally: dict[tuple[str, str, str], int], listed: int, unanswered: list[Row]) -> dict[str, Any]:
    by_cause: dict[str, int] = {}
    by_kind: dict[str, int] = {}
    by_receiver: dict[str, int] = {}
    for (k, cause, r), n in tally.items():
        by_cause[cause] = by_cause.get(cause, 0) + n
        by_kind[k] = by_kind.get(k, 0) + n
        by_receiver[r] = by_receiver.get(r, 0) + n
    return {
        "dropped": sum(tally.values()),
        "listed": listed,
        "unanswered": len(unanswered),
        "by_cause": dict(sorted(by_cause.items())),
        "by_kind": dict(sorted(by_kind.items())),
        "by_receiver": dict(sorted(by_receiver.items())),
    }


def _late_candidates(
    rf: dict[str, RfMsg],
    last: dict[str, LastCounters],
    byes: dict[str, int],
) -> dict[str, tuple[int, list[str], int]]:
    """Per incarnation with a bye: (its last act tick, ids of others' messages sent since, its bye's rf_dropped)."""
    out: dict[str, tuple[int, list[str], int]] = {}
    ticks = [last[k].tick for k in byes if k in last]
    if not ticks:
        return out
    floor = min(ticks)
    recent = [(i, m) for i, m in rf.items() if m.tick >= floor]  # only the last ticks' messages can be late
    for key, bye in byes.items():
        lc = last.get(key)
        if lc is None:
            continue
        name = key.rsplit(".", 1)[0]
        out[key] = (lc.tick, [i for i, m in recent if m.sender != name and m.tick >= lc.tick], bye)
    return out


def _check(
    meta: Any,
    rf: dict[str, RfMsg],
    last: dict[str, LastCounters],
    late: dict[str, tuple[int, list[str], int]],
    per_inc: dict[str, int],
    late_decided: set[tuple[str, str]],
    reader: TraceReader,
) -> dict[str, Any]:
    """The drops in the trace against each incarnation's own rf_dropped counter (in its last act and its bye)."""
    plan = meta.faults if meta.scenario_data else None
    reach = _reach(reader, meta, plan)
    per: dict[str, Any] = {}
    for key in sorted(set(last) | set(per_inc)):
        lc = last.get(key)
        row: dict[str, Any] = {
            "trace": per_inc.get(key, 0),
            "last_act": lc.counters.rf_dropped if lc else None,
            "last_act_tick": lc.tick if lc else None,
        }
        if key in late and plan is not None:
            # Messages heard after the creature's last act are decided and counted, never traced: recompute them.
            # It may leave before it hears one sent at the last tick, so this is what its bye may count, at most.
            name = key.rsplit(".", 1)[0]
            tick, ids, bye = late[key]
            undecided = [rf[i] for i in ids if (key, i) not in late_decided]
            if plan.radio.on:
                # With a range, what was sent after its last act's tick waits for links it never gets.
                undecided = [m for m in undecided if m.tick <= tick]
            row.update(
                bye=bye,
                after_last_act=sum(
                    1
                    for m in undecided
                    if not decide(
                        plan, meta.seed, tag_of(type(m)), m.sender, m.inc, m.seq, name, m.tick, reach(m, name)
                    ).due
                ),
            )
        per[key] = row
    total_trace = sum(per_inc.values())
    total_acts = sum(lc.counters.rf_dropped for lc in last.values())
    out: dict[str, Any] = {
        "dropped_in_trace": total_trace,
        "rf_dropped_in_last_acts": total_acts,
        "equal": total_trace == total_acts,
        "per_incarnation": per,
    }
    if late:
        out["rf_dropped_in_byes"] = sum(b for _t, _i, b in late.values())
        out["decided_after_last_act"] = sum(r.get("after_last_act", 0) for r in per.values())
    return out


def _reach(reader: TraceReader, meta: Any, plan: FaultPlan | None) -> Callable[[RfMsg, str], float]:
    """The radio's loss from a message's sender to a receiver at its send tick, from the trace's frames."""
    if plan is None or not plan.radio.on:
        return lambda _m, _r: 0.0
    cache: dict[int, dict[str, dict[str, float]]] = {}

    def loss(m: RfMsg, receiver: str) -> float:
        if m.tick not in cache:
            before = next((f for _t, f in frames(reader, (m.tick - 1, m.tick - 1))), None)
            links = links_before(plan.radio, before, parse_scenario(meta.scenario_data))
            cache[m.tick] = {r: {link.sender: link.loss for link in row} for r, row in links.items()}
        return cache[m.tick].get(receiver, {}).get(m.sender, 1.0)

    return loss


def _bye_counters(reader: TraceReader) -> dict[str, int]:
    dec = msgspec.json.Decoder(Bye)
    out: dict[str, int] = {}
    for _topic, _t, data in reader.messages(["/act/bye"]):
        try:
            b = dec.decode(data)
        except msgspec.DecodeError:
            continue
        out[f"{b.sender}.{b.inc}"] = b.counters.rf_dropped
    return out
