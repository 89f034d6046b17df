"""`coop trace info`, `lost` and `show`: each returns a JSON-able dict; the CLI prints it."""

from __future__ import annotations

from operator import itemgetter
from typing import Any

import msgspec

from coop_actors.trace.channels import kind_of, tag_of, tick_of_time
from coop_actors.trace.load import (
    ActCounters,
    ActPlan,
    acts,
    fault_messages,
    frames,
    msg_id,
    observations_with_commands,
    rf_messages,
    run_meta,
    scan_stats,
)
from coop_actors.trace.reader import TraceReader
from coop_actors.trace.stats import DROPPED, LastCounters, TraceStats
from protocol.faults import decide
from protocol.messages import HelpClaim, HelpRequest, LocateReply, LocateRequest, Msg, RfMsg

__all__ = ["addressee", "describe_rf", "info", "lost", "rf_row", "show"]

Row = dict[str, Any]


def _link_counts(per: dict[str, int]) -> dict[str, int]:
    dropped = sum(per.get(c, 0) for c in DROPPED)
    return {"delivered": sum(per.values()) - dropped, "dropped": dropped, **dict(sorted(per.items()))}


def info(reader: TraceReader, scan: bool = False) -> dict[str, Any]:
    """Run, seed, faults, ticks, counts per channel, sender and kind, delivered and dropped per link."""
    meta = run_meta(reader)
    st = None if scan else reader.stats()
    source = "stats"
    if st is None:
        st, source = scan_stats(reader), "scan"
    channels = reader.channel_counts()
    if channels is None:
        channels = {topic: sum(per.values()) for topic, per in st.counts.items()}
    per_sender: dict[str, dict[str, int]] = {}
    kinds: dict[str, int] = {}
    for topic, per in st.counts.items():
        kind = kind_of(topic)
        for sender, n in per.items():
            row = per_sender.setdefault(sender, {})
            row[kind] = row.get(kind, 0) + n
            kinds[kind] = kinds.get(kind, 0) + n
    return {
        "file": reader.info(),
        "source": source,
        "run": meta.run_id,
        "seed": meta.seed,
        "scenario": meta.scenario,
        "faults": msgspec.to_builtins(meta.faults) if meta.scenario_data else {},
        "ticks": st.ticks,
        "frames": st.frames,
        "outcome": st.outcome,
        "messages": sum(channels.values()),
        "channels": dict(sorted(channels.items())),
        "kinds": dict(sorted(kinds.items())),
        "senders": {s: {"total": sum(k.values()), **dict(sorted(k.items()))} for s, k in sorted(per_sender.items())},
        "links": {name: _link_counts(per) for name, per in sorted(st.links.items())},
        "decisions": {kind: _link_counts(per) for kind, per in sorted(st.kinds.items())},
    }


def addressee(m: RfMsg) -> str | None:
    """Whom a message is for (None: everyone)."""
    to = getattr(m, "to", None)
    if to is None:
        to = getattr(m, "helper", None)
    return str(to) if to is not None else None


def describe_rf(m: RfMsg) -> str:
    """The fields of an RF message worth a glance, as text."""
    skip = {"run", "sender", "inc", "seq", "tick", "to", "cause", "visited"}
    parts = []
    for name in m.__struct_fields__:
        if name in skip:
            continue
        v = getattr(m, name)
        if v is None or v == "" or v == []:
            continue
        parts.append(f"{name}={v}")
    cause = getattr(m, "cause", None)
    if cause is not None:
        parts.append(f"cause={cause}")
    return " ".join(parts)


def rf_row(t: int, m: RfMsg) -> Row:
    """One show line for an RF message."""
    kind = tag_of(type(m))
    to = addressee(m)
    cause = getattr(m, "cause", None)
    return {
        "tick": m.tick,
        "t": t,
        "kind": kind,
        "id": msg_id(m),
        "sender": m.sender,
        "to": to,
        "cause": str(cause) if cause is not None else None,
        "text": f"{m.sender} -> {to or '*'} {kind} {msg_id(m)} {describe_rf(m)}".rstrip(),
        "msg": msgspec.to_builtins(m),
    }


# ------------------------------------------------------------------ lost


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
    for _t, fd in fault_messages(reader):
        key = f"{fd.receiver}.{fd.inc}"
        cands = late.get(key)
        r = fd.receiver
        n = 0
        for (sender, inc, seq), k, sent_tick, due, cause in fd.items:
            if cands is not None and sent_tick >= cands[0]:
                late_decided.add((key, f"{sender}.{inc}.{seq}"))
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
    listed.sort(key=itemgetter("sent_tick"))  # stable: file order within a tick
    unanswered = _unanswered(rf, dropped_at, kind)
    return {
        "run": meta.run_id,
        "kind": kind,
        "complete": reader.complete,
        "every": everything,
        "dropped": listed,
        "unanswered": unanswered,
        "counts": _counts(tally, len(listed), unanswered),
        "check": _check(meta, rf, last, late, per_inc, late_decided),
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
) -> dict[str, Any]:
    """The drops in the trace against each incarnation's own rf_dropped counter (in its last act and its bye)."""
    plan = meta.faults if meta.scenario_data else None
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
            name = key.rsplit(".", 1)[0]
            _tick, ids, bye = late[key]
            undecided = [rf[i] for i in ids if (key, i) not in late_decided]
            row.update(
                bye=bye,
                after_last_act=sum(
                    1
                    for m in undecided
                    if not decide(plan, meta.seed, tag_of(type(m)), m.sender, m.inc, m.seq, name, m.tick).due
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


def _bye_counters(reader: TraceReader) -> dict[str, int]:
    from protocol.messages import Bye

    dec = msgspec.json.Decoder(Bye)
    out: dict[str, int] = {}
    for _topic, _t, data in reader.messages(["/act/bye"]):
        try:
            b = dec.decode(data)
        except msgspec.DecodeError:
            continue
        out[f"{b.sender}.{b.inc}"] = b.counters.rf_dropped
    return out


# ------------------------------------------------------------------ show


def _involves(row: Row, creature: str) -> bool:
    return creature in row.get("who", ()) or row.get("sender") == creature or row.get("to") == creature


def show(
    reader: TraceReader,
    creature: str | None = None,
    kind: str | None = None,
    ticks: tuple[int, int] | None = None,
    follow: str | None = None,
) -> dict[str, Any]:
    """Messages, drops, events, plan changes and commands in tick order."""
    rows: list[Row] = []
    chain: set[str] | None = None
    if follow is not None:
        from coop_actors.trace.explain import descendants

        chain = descendants(reader, follow)
    for t, m in rf_messages(reader, ticks):
        if chain is None or msg_id(m) in chain:
            rows.append(rf_row(t, m))
    for t, fd in fault_messages(reader, ticks):
        for (sender, inc, seq), k, sent_tick, due, cause in fd.items:
            ident = f"{sender}.{inc}.{seq}"
            if cause == "deliver" or (chain is not None and ident not in chain):
                continue
            when = f" due {due}" if due else f" (sent t={sent_tick})"
            rows.append(
                {
                    "tick": fd.tick,
                    "t": t,
                    "kind": "drop" if not due else cause,
                    "msg_kind": k,
                    "id": ident,
                    "sender": sender,
                    "to": fd.receiver,
                    "text": f"{sender} -> {fd.receiver} {k} {ident} {cause}{when}",
                }
            )
    if chain is None:
        rows.extend(_event_rows(reader, ticks))
    rows = [
        r
        for r in rows
        if (creature is None or _involves(r, creature))
        and (kind is None or r["kind"] == kind or r.get("msg_kind") == kind)
    ]
    rows.sort(key=lambda r: (r["tick"], r["t"]))
    for r in rows:
        r.pop("t", None)
        r.pop("who", None)
    return {"run": run_meta(reader).run_id, "rows": rows}


def _event_rows(reader: TraceReader, ticks: tuple[int, int] | None) -> list[Row]:
    rows: list[Row] = []
    framed: set[int] = set()
    for t, f in frames(reader, ticks):
        framed.add(f.tick)
        for ev in f.events:
            rows.append(_ev_row(t, ev))
    plans: dict[str, str] = {}
    for t, a in acts(reader, ActPlan, ticks):
        if plans.get(a.sender) != a.plan:
            plans[a.sender] = a.plan
            rows.append(
                {
                    "tick": a.tick,
                    "t": t,
                    "kind": "plan",
                    "sender": a.sender,
                    "text": f"{a.sender} plan: {a.plan or '-'}",
                }
            )
        if a.tick not in framed:
            rows.extend(_ev_row(t, ev) for ev in a.events)  # a cut trace may hold acts whose frame was lost
    seen: set[bytes] = set()
    for t, o in observations_with_commands(reader, ticks):
        for c in o.commands:
            key = msgspec.msgpack.encode((o.tick, c))  # a tick the world sent again repeats its commands
            if key not in seen:
                seen.add(key)
                rows.append(_cmd_row(t, o.tick, c))
    return rows


def _ev_row(t: int, ev: Any) -> Row:
    who = {v for v in (ev.creature, ev.helper, ev.by, ev.other) if v}
    extra = " ".join(f"{k}={v}" for k, v in msgspec.to_builtins(ev).items() if k not in ("tick", "kind", "creature"))
    return {
        "tick": ev.tick,
        "t": t,
        "kind": ev.kind,
        "sender": ev.creature,
        "who": who,
        "text": f"{ev.creature} {ev.kind} {extra}".rstrip(),
        "event": msgspec.to_builtins(ev),
    }


def _cmd_row(t: int, tick: int, c: Msg) -> Row:
    target = getattr(c, "creature", None) or getattr(c, "name", None)
    envelope = ("run", "sender", "inc", "seq", "tick", "type")
    fields = {k: v for k, v in msgspec.to_builtins(c).items() if k not in envelope}
    return {
        "tick": tick,
        "t": t,
        "kind": "command",
        "sender": "operator",
        "to": target,
        "text": f"operator {tag_of(type(c))} " + " ".join(f"{k}={v}" for k, v in fields.items()),
    }


def ticks_of(t: int) -> int:
    return tick_of_time(t)
