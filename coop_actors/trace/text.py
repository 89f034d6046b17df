"""Plain-text renderings of the `coop trace` verbs' results, one line per fact."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

from coop_actors.trace.plain import faults_text, value_text
from coop_actors.wording import count

__all__ = ["TEXT", "cut_text"]

Out = dict[str, Any]


def cut_text(cut: int | None) -> str:
    """How a cut file is read: the ticks it holds whole, which every verb reads alone."""
    if cut is None or cut < 0:
        return "cut before its first whole tick (its writer did not finish): nothing to read"
    return f"cut at tick {cut} (its writer did not finish): ticks 0..{cut} are whole and read, the rest is not"


def _w(line: str = "") -> None:
    sys.stdout.write(line + "\n")


def _info(out: Out, _args: argparse.Namespace) -> None:
    f = out["file"]
    state = (
        "complete"
        if f["complete"]
        else f"{cut_text(f.get('cut_at'))}; read {f['readable_bytes']} of {f['bytes']} bytes"
    )
    _w(f"trace {f['path']}  {f['bytes']} bytes  {f['chunks']} chunks  ({state})")
    _w(f"run {out['run'] or '?'}  scenario {out['scenario'] or '?'}  seed {out['seed']}")
    _w(
        f"ticks {out['ticks']} ({out['frames']} world frames)  outcome {out['outcome'] or '-'}  "
        f"messages {out['messages']}  (counts from {out['source']})"
    )
    _w("faults " + faults_text(out["faults"]))
    _w("channels:")
    for topic, n in out["channels"].items():
        _w(f"  {topic:<22} {n:>9}")
    _w("per sender:")
    for sender, kinds in out["senders"].items():
        rest = " ".join(f"{k}={n}" for k, n in kinds.items() if k != "total")
        _w(f"  {sender:>10} {kinds['total']:>9}  {rest}")
    if out["decisions"]:
        _w("injector decisions per kind (delivered / dropped):")
        for kind, c in out["decisions"].items():
            _w(f"  {kind:<14} {c['delivered']:>8} / {c['dropped']:<8} " + _causes(c))
    if out["links"]:
        _w("links (delivered / dropped):")
        for link, c in out["links"].items():
            _w(f"  {link:<14} {c['delivered']:>8} / {c['dropped']:<8} " + _causes(c))


def _causes(c: dict[str, int]) -> str:
    return " ".join(f"{k}={v}" for k, v in c.items() if k not in ("delivered", "dropped"))


def _show(out: Out, _args: argparse.Namespace) -> None:
    for r in out["rows"]:
        _w(f"t={r['tick']:<6} {r['kind']:<14} {r['text']}")
    if not out["rows"]:
        _w("(nothing matches)")


def _lost(out: Out, _args: argparse.Namespace) -> None:
    c = out["counts"]
    kind = f" of kind {out['kind']}" if out["kind"] else ""
    pending = f" ({out['pending']} more sent in the last ticks read, still pending)" if out.get("pending") else ""
    _w(f"{c['dropped']} deliveries{kind} dropped, {c['unanswered']} requests unanswered{pending}")
    if c["by_cause"]:
        _w("  by decision: " + " ".join(f"{k}={v}" for k, v in c["by_cause"].items()))
        _w("  by kind:     " + " ".join(f"{k}={v}" for k, v in c["by_kind"].items()))
    if out["dropped"]:
        note = "" if out["every"] else " (at the creature each was for; chirps and overheard ones with --all)"
        _w(f"dropped{note}:")
        for r in out["dropped"]:
            _w(f"  t={r['sent_tick']:<6} {r['msg']:<14} {r['kind']:<13} {r['sender']}->{r['receiver']:<6} {r['cause']}")
    if out["unanswered"]:
        _w("unanswered requests:")
        for r in out["unanswered"]:
            at = f"  dropped at {', '.join(r['dropped_at'])}" if r["dropped_at"] else ""
            _w(f"  t={r['tick']:<6} {r['msg']:<14} {r['kind']:<11} {r['sender']} -> {r['to'] or '*'} {r['text']}{at}")
    ck = out["check"]
    verdict = "equal" if ck["equal"] else "DIFFERENT"
    _w(
        f"check: {ck['dropped_in_trace']} drops in the trace, {ck['rf_dropped_in_last_acts']} rf_dropped in the "
        f"creatures' last acts ({verdict})"
    )
    if "rf_dropped_in_byes" in ck:
        late, trace, byes = ck["decided_after_last_act"], ck["dropped_in_trace"], ck["rf_dropped_in_byes"]
        # A message sent at the last tick may reach a creature before its bye or not: a race the seed cannot decide.
        _w(
            f"       {byes} rf_dropped in their byes = {trace} in the trace + {byes - trace} of the {late} drops "
            "the seed decides for final-tick messages (heard before the bye or not) "
            f"({'consistent' if trace <= byes <= trace + late else 'DIFFERENT'})"
        )


def _why(out: Out, _args: argparse.Namespace) -> None:
    _w(f"{out['creature']} (incarnation {out['inc']}) at tick {out['tick']} (its act of tick {out['act_tick']})")
    _w(f"  plan: {out['plan'] or '-'}")
    if len(out["plan_history"]) > 1:
        _w("  plan history: " + " | ".join(f"t={h['tick']} {h['plan'] or '-'}" for h in out["plan_history"]))
    _w("open requests:" if out["open_requests"] else "open requests: none")
    for r in out["open_requests"]:
        _w(f"  t={r['tick']:<6} {r['text']}")
    if out["help_episodes"]:
        _w("help episodes:")
        for ep in out["help_episodes"]:
            until = f" until t={ep['until']}" if "until" in ep else ""
            _w(
                f"  {ep['owner']} episode {ep['episode']} since t={ep['since']}{until}: {ep['status']}; "
                f"claimed by {', '.join(ep['claims']) or 'nobody'}; helper {ep['helper'] or 'none'}"
            )
    if out["events"]:
        _w("events (stuck, help, located, ...):")
        for e in out["events"]:
            extra = " ".join(f"{k}={v}" for k, v in e.items() if k not in ("tick", "kind", "creature"))
            _w(f"  t={e['tick']:<6} {e['creature']} {e['kind']} {extra}".rstrip())
    links = out["faults"]["links"]
    _w("faults on its links:" if links else "faults on its links: none")
    for link, per in links.items():
        _w(f"  {link:<14} " + " ".join(f"{k}={v}" for k, v in per.items()))
    robot = out["faults"].get("robot", {})
    _w("robot faults the world made: " + (" ".join(f"{k}={v}" for k, v in robot.items()) or "none"))
    for r in out["faults"].get("robot_recent", [])[-5:]:
        what = " ".join(f"{k}={v}" for k, v in r.items() if k not in ("tick", "fault") and v is not None)
        _w(f"  t={r['tick']:<6} {r['fault']} {what}".rstrip())
    for n, chain in enumerate(out["chains"]):
        _w(
            "causal chain back from its last message:"
            if n == 0 and chain[0].get("sender") == out["creature"]
            else "causal chain back from the last answer addressed to it:"
        )
        for i, row in enumerate(chain):
            _w(f"  {'  ' * i}t={row['tick']} {row['text']}")
    if out["delivered_last"]:
        _w("delivered at its last act: " + ", ".join(out["delivered_last"]))
    found = out.get("violations", [])
    _w("checker violations naming it:" if found else "checker violations naming it: none")
    for v in found:
        ids = f" [{' '.join(v['messages'])}]" if v["messages"] else ""
        _w(f"  t={v['tick']:<6} {v['checker']}: {v['detail']}{ids}")
    total = out.get("violations_in_trace", 0)
    if total:
        _w(f"the trace's checkers found {count(total, 'violation')} in all (exit code {out['exit_code']})")


def _diff(out: Out, _args: argparse.Namespace) -> None:
    if out["same"]:
        _w(f"same: no difference over {out['a']['ticks']} ticks")
        return
    _w(f"traces diverge at tick {out['first_tick']}")
    for d in out["differences"]:
        name = f" {d['name']}" if "name" in d else ""
        if d["what"] == "act" and "fields" in d:
            for k, v in d["fields"].items():
                _w(f"  act {d['name']}.{k}: {value_text(v['a'])} | {value_text(v['b'])}")
        elif isinstance(d.get("a"), dict) and isinstance(d.get("b"), dict):
            # Two versions of one body or object: only what differs.
            a, b = d["a"], d["b"]
            changed = [k for k in dict.fromkeys([*a, *b]) if a.get(k) != b.get(k)]
            pairs = (f"{k} {_or_none(a.get(k))} | {_or_none(b.get(k))}" for k in changed)
            _w(f"  {d['what']}{name}: " + ", ".join(pairs))
        else:
            _w(f"  {d['what']}{name}: {_or_none(d.get('a'))} | {_or_none(d.get('b'))}")


def _or_none(v: Any) -> str:
    return "(none)" if v is None else value_text(v)


def _render(out: Out, _args: argparse.Namespace) -> None:
    _w(f"wrote {count(out['frames'], 'picture')} to {out['out']}")


def _replay(out: Out, args: argparse.Namespace) -> None:
    how = "a wall-clock run" if out["wall_clock"] else "a lockstep run"
    _w(f"replayed {args.file} ({how}) in lockstep on its own schedule: {out['ticks']} ticks, outcome {out['outcome']}")
    _w(f"digest {out['digest']} (the trace's: {out['recorded_digest']}): {'the same' if out['same'] else 'DIFFERENT'}")
    d = out["diverged"]
    if d is not None:
        _w(f"first act made otherwise: {d['creature']} at tick {d['tick']} ({d['field']})")
    _w(f"checkers: {out['violations']} violations; late RF copies {out['late']}")
    _w(f"verdict: {out['verdict']} (exit code {out['exit_code']})")


TEXT: dict[str, Callable[[Out, argparse.Namespace], None]] = {
    "info": _info,
    "show": _show,
    "lost": _lost,
    "why": _why,
    "diff": _diff,
    "render": _render,
    "replay": _replay,
}
