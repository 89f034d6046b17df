"""`coop trace why` and `diff`: a creature's situation and the chains behind it, and where two runs part."""

from __future__ import annotations

from typing import Any

import msgspec

from coop_actors.trace.channels import tag_of
from coop_actors.trace.load import acts, acts_of, fault_messages, frames, msg_id, rf_messages, run_meta
from coop_actors.trace.medium import out_of_range
from coop_actors.trace.reader import TraceError, TraceReader
from coop_actors.trace.rows import Row, addressee, cause_of, rf_row
from protocol.errors import CoopError
from protocol.messages import (
    Act,
    Event,
    HelpCancel,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpProgress,
    HelpRequest,
    LocateReply,
    LocateRequest,
    RfMsg,
    WorldFrame,
)

__all__ = ["diff", "why"]

QUIET_EVENTS = {"encounter"}  # too frequent to explain anything


# ------------------------------------------------------------------ why


def why(reader: TraceReader, creature: str, tick: int | None = None) -> dict[str, Any]:
    """What a creature was doing at a tick and why: plan, open requests, episodes, faults, the chain behind it."""
    mine = [a for _t, a in acts_of(reader, creature)]
    if not mine:
        raise TraceError(f"{reader.path}: no acts of creature {creature!r} in the trace")
    mine.sort(key=lambda a: (a.tick, a.inc))
    at_tick = tick if tick is not None else mine[-1].tick
    upto = [a for a in mine if a.tick <= at_tick] or mine[:1]
    now = upto[-1]
    history: list[Row] = []
    for a in upto:
        if not history or history[-1]["plan"] != a.plan:
            history.append({"tick": a.tick, "plan": a.plan})
    rf: dict[str, tuple[int, RfMsg]] = {}
    for t, m in rf_messages(reader, (0, at_tick)):
        rf.setdefault(msg_id(m), (t, m))
    msgs = {k: m for k, (_t, m) in rf.items()}
    return {
        "run": run_meta(reader).run_id,
        "creature": creature,
        "tick": at_tick,
        "act_tick": now.tick,
        "inc": now.inc,
        "plan": now.plan,
        "plan_history": history[-12:],
        "open_requests": _open_requests(creature, msgs),
        "help_episodes": _episodes(creature, msgs),
        "events": _events(reader, creature, at_tick, mine)[-30:],
        "faults": _faults(reader, creature, at_tick, msgs),
        "chains": _chains_back(creature, msgs, rf),
        "delivered_last": [str(i) for i in now.delivered],
        "counters": msgspec.to_builtins(now.counters),
        **_violations(reader, creature),
    }


def _violations(reader: TraceReader, creature: str) -> dict[str, Any]:
    """The ground-truth checkers' violations that name the creature (tick, message ids), and how many in all."""
    from coop_actors.audit import audit
    from coop_actors.audit.from_trace import transcript_of

    try:
        found = audit(transcript_of(reader.path))
    except CoopError:
        return {"violations": [], "violations_in_trace": 0}  # a trace without its scenario cannot be checked
    mine = [
        {"checker": name, "tick": v.tick, "detail": v.detail, "messages": [str(m) for m in v.messages]}
        for name, vs in found.items()
        for v in vs
        if creature in v.creatures or not v.creatures
    ]
    return {"violations": mine, "violations_in_trace": sum(len(vs) for vs in found.values())}


def _open_requests(creature: str, msgs: dict[str, RfMsg]) -> list[Row]:
    answered = {cause_of(m) for m in msgs.values() if isinstance(m, LocateReply | HelpClaim)}
    out = []
    for ident, m in msgs.items():
        if m.sender == creature and isinstance(m, LocateRequest | HelpRequest) and ident not in answered:
            out.append(
                {
                    "tick": m.tick,
                    "msg": ident,
                    "kind": tag_of(type(m)),
                    "to": addressee(m),
                    "text": rf_row(0, m)["text"],
                }
            )
    return sorted(out, key=lambda r: (r["tick"], r["msg"]))


def _episodes(creature: str, msgs: dict[str, RfMsg]) -> list[Row]:
    """Help episodes the creature asked for or served, from the help messages."""
    eps: dict[tuple[str, int], Row] = {}
    for ident, m in sorted(msgs.items(), key=lambda kv: kv[1].tick):
        if isinstance(m, HelpRequest):
            owner = m.sender
        elif isinstance(m, HelpClaim | HelpProgress | HelpDone):
            owner = m.to
        elif isinstance(m, HelpConfirm | HelpCancel):
            owner = m.sender
        else:
            continue
        ep = eps.setdefault(
            (owner, m.episode),
            {
                "owner": owner,
                "episode": m.episode,
                "requests": [],
                "claims": [],
                "helper": None,
                "status": "open",
                "since": m.tick,
            },
        )
        if isinstance(m, HelpRequest):
            ep["requests"].append(ident)
        elif isinstance(m, HelpClaim):
            ep["claims"].append(m.sender)
        elif isinstance(m, HelpConfirm):
            ep["helper"] = m.helper
        elif isinstance(m, HelpDone):
            ep["status"] = "done" if m.success else "failed"
            ep["until"] = m.tick
        elif isinstance(m, HelpCancel):
            ep["status"] = "cancelled"
            ep["until"] = m.tick
    return [
        ep for ep in eps.values() if ep["owner"] == creature or ep["helper"] == creature or creature in ep["claims"]
    ]


def _events(reader: TraceReader, creature: str, at_tick: int, mine: list[Act]) -> list[Row]:
    seen: list[Event] = []
    framed = False
    for _t, f in frames(reader, (0, at_tick)):
        framed = True
        seen.extend(e for e in f.events if creature in (e.creature, e.helper, e.by, e.other))
    if not framed:  # a trace cut before its frames: the creature's own events are still in its acts
        seen = [e for a in mine if a.tick <= at_tick for e in a.events]
    return [{"tick": e.tick, **msgspec.to_builtins(e)} for e in seen if e.kind not in QUIET_EVENTS]


def _faults(reader: TraceReader, creature: str, at_tick: int, msgs: dict[str, RfMsg]) -> dict[str, Any]:
    links: dict[str, dict[str, int]] = {}
    recent: list[Row] = []
    # The radio's range never carried these, so no injector decided them: recomputed from the frames.
    for m, r in out_of_range(reader, run_meta(reader), msgs):
        if creature not in (m.sender, r):
            continue
        per = links.setdefault(f"{m.sender}->{r}", {})
        per["out_of_range"] = per.get("out_of_range", 0) + 1
        row = {"tick": m.tick, "msg": msg_id(m), "kind": tag_of(type(m)), "link": f"{m.sender}->{r}"}
        recent.append({**row, "cause": "out_of_range", "due": []})
    for _t, fd in fault_messages(reader, (0, at_tick)):
        r = fd.receiver
        for (s, inc, seq), kind, _sent, due, cause in fd.items:
            if creature not in (s, r) or cause == "deliver":
                continue
            per = links.setdefault(f"{s}->{r}", {})
            per[cause] = per.get(cause, 0) + 1
            recent.append(
                {
                    "tick": fd.tick,
                    "msg": f"{s}.{inc}.{seq}",
                    "kind": kind,
                    "link": f"{s}->{r}",
                    "cause": cause,
                    "due": due,
                }
            )
    recent.sort(key=lambda r: (r["tick"], r["msg"]))
    return {"links": dict(sorted(links.items())), "recent": recent[-12:], **_robot_faults(reader, creature, at_tick)}


def _robot_faults(reader: TraceReader, creature: str, at_tick: int) -> dict[str, Any]:
    """The world's robot-fault decisions about the creature (from the frames): counts by kind, and the latest."""
    kinds: dict[str, int] = {}
    latest: list[Row] = []
    for _t, f in frames(reader, (0, at_tick)):
        for e in f.events:
            if e.kind == "robot_fault" and e.creature == creature:
                kinds[e.reason or ""] = kinds.get(e.reason or "", 0) + 1
                latest.append({"tick": e.tick, "fault": e.reason, "object": e.object, "magnitude": e.x})
    return {"robot": dict(sorted(kinds.items())), "robot_recent": latest[-12:]}


def _chain(start: RfMsg, msgs: dict[str, RfMsg], rf: dict[str, tuple[int, RfMsg]]) -> list[Row]:
    """start, then its cause, its cause's cause, ... as show rows."""
    chain: list[Row] = []
    seen: set[str] = set()
    cur: RfMsg | None = start
    while cur is not None and msg_id(cur) not in seen:
        seen.add(msg_id(cur))
        row = rf_row(rf[msg_id(cur)][0], cur)
        chain.append({k: v for k, v in row.items() if k not in ("msg", "t")})
        c = cause_of(cur)
        if c is None:
            break
        cur = msgs.get(c)
        if cur is None:
            chain.append({"tick": None, "id": c, "kind": "?", "text": f"{c} (not in the trace)"})
    return chain


def _chains_back(creature: str, msgs: dict[str, RfMsg], rf: dict[str, tuple[int, RfMsg]]) -> list[list[Row]]:
    """Chains back from the creature's last message, and from the last caused message addressed to it."""
    order = sorted(msgs.values(), key=lambda m: (m.tick, m.seq))
    starts: list[RfMsg] = []
    sent = [m for m in order if m.sender == creature]
    if sent:
        starts.append(sent[-1])
    to_me = [m for m in order if m.sender != creature and addressee(m) == creature and cause_of(m) is not None]
    if to_me:
        starts.append(to_me[-1])
    chains: list[list[Row]] = []
    covered: set[str] = set()
    for m in starts:
        if msg_id(m) in covered:
            continue
        chain = _chain(m, msgs, rf)
        covered.update(str(r.get("id")) for r in chain)
        chains.append(chain)
    return chains


# ------------------------------------------------------------------ diff

_ACT_FIELDS = ("inc", "heading", "speed", "arm", "sense", "rf_count", "delivered", "events", "plan")


def _act_view(a: Act) -> dict[str, Any]:
    return {k: msgspec.to_builtins(getattr(a, k)) for k in _ACT_FIELDS}


def _frame_view(f: WorldFrame) -> dict[str, Any]:
    return {
        "bodies": msgspec.to_builtins(f.bodies),
        "objects": msgspec.to_builtins(f.objects),
        "events": msgspec.to_builtins(f.events),
    }


def _frames_by_tick(reader: TraceReader) -> dict[int, WorldFrame]:
    return {f.tick: f for _t, f in frames(reader)}


def diff(a: TraceReader, b: TraceReader) -> dict[str, Any]:
    """The first tick at which two traces differ (world frames and acts), and what differs there."""
    fa, fb = _frames_by_tick(a), _frames_by_tick(b)
    common = sorted(set(fa) & set(fb))
    first: int | None = None
    for t in common:
        da, db = fa[t].digest, fb[t].digest
        # The digest runs over acts and frames of every tick so far: the first mismatch is the first divergence.
        same = da == db if da and db else _frame_view(fa[t]) == _frame_view(fb[t]) and _acts_equal(a, b, t)
        if not same:
            first = t
            break
    out: dict[str, Any] = {
        "a": {"path": a.path, "run": run_meta(a).run_id, "ticks": max(fa, default=0)},
        "b": {"path": b.path, "run": run_meta(b).run_id, "ticks": max(fb, default=0)},
    }
    if first is None:
        if set(fa) == set(fb):
            return {**out, "same": True, "first_tick": None, "differences": []}
        first = (max(common) + 1) if common else 1
        return {
            **out,
            "same": False,
            "first_tick": first,
            "differences": [{"what": "length", "a": max(fa, default=0), "b": max(fb, default=0)}],
        }
    diffs = _frame_diffs(fa[first], fb[first]) + _act_diffs(a, b, first)
    return {**out, "same": False, "first_tick": first, "differences": diffs}


def _acts_at(r: TraceReader, t: int) -> dict[str, Act]:
    return {x.sender: x for _t, x in acts(r, Act, (t, t)) if x.tick == t}


def _acts_equal(a: TraceReader, b: TraceReader, t: int) -> bool:
    xa, xb = _acts_at(a, t), _acts_at(b, t)
    return xa.keys() == xb.keys() and all(_act_view(xa[k]) == _act_view(xb[k]) for k in xa)


def _frame_diffs(x: WorldFrame, y: WorldFrame) -> list[Row]:
    out: list[Row] = []
    bx, by = {p.name: p for p in x.bodies}, {p.name: p for p in y.bodies}
    for name in sorted(set(bx) | set(by)):
        p, q = bx.get(name), by.get(name)
        if p != q:
            out.append({"what": "body", "name": name, "a": msgspec.to_builtins(p), "b": msgspec.to_builtins(q)})
    ox, oy = {o.name: o for o in x.objects}, {o.name: o for o in y.objects}
    for name in sorted(set(ox) | set(oy)):
        if ox.get(name) != oy.get(name):
            out.append(
                {
                    "what": "object",
                    "name": name,
                    "a": msgspec.to_builtins(ox.get(name)),
                    "b": msgspec.to_builtins(oy.get(name)),
                }
            )
    ex, ey = msgspec.to_builtins(x.events), msgspec.to_builtins(y.events)
    only_a = [e for e in ex if e not in ey]
    only_b = [e for e in ey if e not in ex]
    if only_a or only_b:
        out.append({"what": "events", "a": only_a, "b": only_b})
    return out


def _act_diffs(a: TraceReader, b: TraceReader, t: int) -> list[Row]:
    xa, xb = _acts_at(a, t), _acts_at(b, t)
    out: list[Row] = []
    for name in sorted(set(xa) | set(xb)):
        va = _act_view(xa[name]) if name in xa else None
        vb = _act_view(xb[name]) if name in xb else None
        if va is None or vb is None:
            out.append({"what": "act", "name": name, "a": va, "b": vb})
            continue
        fields = {k: {"a": va[k], "b": vb[k]} for k in _ACT_FIELDS if va[k] != vb[k]}
        if fields:
            out.append({"what": "act", "name": name, "fields": fields})
    return out
