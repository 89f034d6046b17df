"""`coop trace info` and `show`: each returns a JSON-able dict; the CLI prints it."""

from __future__ import annotations

from typing import Any

import msgspec

from coop_actors.trace.channels import kind_of, tag_of
from coop_actors.trace.load import (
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
from coop_actors.trace.medium import out_of_range
from coop_actors.trace.reader import TraceReader
from coop_actors.trace.rows import Row, descendants, rf_row
from coop_actors.trace.stats import DROPPED, REORDERED
from protocol.messages import Msg

__all__ = ["info", "show"]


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
    links, decided = {k: dict(v) for k, v in st.links.items()}, {k: dict(v) for k, v in st.kinds.items()}
    if meta.scenario_data and meta.faults.radio.on:
        # A ranged bus never carries a message out of range, so no injector decided it: recomputed from the frames.
        rf = {msg_id(m): m for _t, m in rf_messages(reader)}
        for m, r in out_of_range(reader, meta, rf):
            for per in (links.setdefault(f"{m.sender}->{r}", {}), decided.setdefault(tag_of(type(m)), {})):
                per["out_of_range"] = per.get("out_of_range", 0) + 1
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
        "links": {name: _link_counts(per) for name, per in sorted(links.items())},
        "decisions": {kind: _link_counts(per) for kind, per in sorted(decided.items())},
    }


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
        chain = descendants(reader, follow)
    for t, m in rf_messages(reader, ticks):
        if chain is None or msg_id(m) in chain:
            rows.append(rf_row(t, m))
    for t, fd in fault_messages(reader, ticks):
        for (sender, inc, seq), k, sent_tick, due, cause in fd.items:
            ident = f"{sender}.{inc}.{seq}"
            if cause == "deliver" or (chain is not None and ident not in chain):
                continue
            if not due:
                when = f" (sent t={sent_tick})"
            elif cause in REORDERED:
                when = f" held back: sent t={sent_tick}, due {due}"
            else:
                when = f" due {due}"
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
