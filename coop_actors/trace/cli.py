"""The ``coop trace VERB FILE`` sub-commands (kept import-light: heavy modules load per command)."""

from __future__ import annotations

import argparse
import os
import sys
from typing import Any

from coop_actors.exits import EXIT_FAILED, EXIT_OK, EXIT_VIOLATIONS, Handler, verdict_fields
from protocol.notation import parse_range

__all__ = ["TRACE_COMMANDS", "add_trace_parser"]

VERBS = ("info", "show", "lost", "why", "diff", "render", "replay")


def add_trace_parser(sub: Any) -> None:
    """The ``trace`` sub-command and its verbs."""
    tr = sub.add_parser("trace", help="inspect a recorded MCAP trace")
    verbs = tr.add_subparsers(dest="verb", required=True)
    p = verbs.add_parser("info", help="run, seed, faults, ticks, counts per channel, sender, kind and link")
    p.add_argument("file")
    p.add_argument("--scan", action="store_true", help="count by reading every message, not the recorder's totals")
    p = verbs.add_parser("show", help="messages and events in tick order")
    p.add_argument("file")
    p.add_argument("--creature", default=None)
    p.add_argument(
        "--kind", default=None, help="a message kind (locate_req, ...), drop, plan, command or an event kind"
    )
    p.add_argument("--ticks", default=None, metavar="A..B", help="N, A..B, A.. or ..B")
    p.add_argument("--follow", default=None, metavar="MSG", help="a message id sender.inc.seq and what it caused")
    p.add_argument("--limit", type=int, default=None, help="print at most this many lines")
    p = verbs.add_parser("lost", help="messages never delivered to some receiver, and unanswered requests")
    p.add_argument("file")
    p.add_argument("--kind", default=None)
    p.add_argument(
        "--all",
        action="store_true",
        help="list every drop, also chirps and messages overheard by creatures they were not for",
    )
    p = verbs.add_parser("why", help="what a creature was doing at a tick, and why")
    p.add_argument("file")
    p.add_argument("creature")
    p.add_argument("--tick", type=int, default=None)
    p = verbs.add_parser("diff", help="the first tick at which two traces diverge")
    p.add_argument("file")
    p.add_argument("other")
    p = verbs.add_parser("render", help="pictures of the work area in the paper's style")
    p.add_argument("file")
    p.add_argument("--ticks", default=None, metavar="A..B", help="N, A..B, A.. or ..B")
    p.add_argument("--every", type=int, default=10, metavar="N", help="draw every N-th tick")
    p.add_argument(
        "--out",
        required=True,
        metavar="FILE.png|FILE.gif|DIR",
        help="one picture (the last tick asked for), an animation, or a folder of frames",
    )
    p.add_argument("--dpi", type=int, default=100, help="pixels per inch of the 8-inch picture (default: 800 px)")
    p = verbs.add_parser("replay", help="run it again in lockstep on its own schedule (a wall-clock run too)")
    p.add_argument("file")
    for name in VERBS:
        verbs.choices[name].add_argument("--json", action="store_true", help="print one JSON document")


def _ticks(args: argparse.Namespace) -> tuple[int, int] | None:
    text = getattr(args, "ticks", None)
    return None if text is None else parse_range(text, "--ticks", minimum=0, open_ended=True)


def _cmd_trace(args: argparse.Namespace) -> int:
    from coop_actors.trace import explain, lost, query, render
    from coop_actors.trace.reader import TraceReader

    if args.verb == "replay":
        return _replay(args)
    ticks = _ticks(args)  # before opening the file: a bad range is the caller's mistake, not the trace's
    if args.verb == "render":
        render.out_kind(args.out)  # so is an --out that is neither FILE.png, FILE.gif nor a folder
    with TraceReader(args.file) as r:
        verb = args.verb
        if r.cut_at is not None and verb != "info":
            from coop_actors.trace.text import cut_text

            sys.stderr.write(f"coop trace {verb}: {args.file} is {cut_text(r.cut_at)}\n")
        if verb == "info":
            out = query.info(r, scan=args.scan)
        elif verb == "show":
            out = query.show(r, args.creature, args.kind, ticks, args.follow)
            if args.limit is not None:
                out["rows"] = out["rows"][: max(0, args.limit)]
        elif verb == "lost":
            out = lost.lost(r, args.kind, every=args.all)
        elif verb == "why":
            out = explain.why(r, args.creature, args.tick)
            # The trace's verdict, whichever creature it names: a script asking why learns that it broke.
            out.update(verdict_fields(EXIT_VIOLATIONS if out["violations_in_trace"] else EXIT_OK))
        elif verb == "diff":
            with TraceReader(args.other) as other:
                out = explain.diff(r, other)
        else:
            out = render.render(r, args.out, ticks, args.every, dpi=args.dpi)
    if r.cut_at is not None and isinstance(out, dict):
        out["cut_at"] = r.cut_at  # a script reading --json learns it too
    try:
        if args.json:
            import msgspec

            # msgspec's encoder: a `lost --json` of a long lossy run is hundreds of thousands of rows.
            sys.stdout.buffer.write(msgspec.json.encode(out) + b"\n")
        else:
            from coop_actors.trace.text import TEXT

            TEXT[verb](out, args)
        sys.stdout.flush()
    except BrokenPipeError:
        # The reader (head, less) went away: not an error of the trace.
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115
        return 0
    if verb == "diff":
        return EXIT_OK if out["same"] else EXIT_FAILED
    return int(out["exit_code"]) if verb == "why" else EXIT_OK


TRACE_COMMANDS: dict[str, Handler] = {"trace": _cmd_trace}


def _replay(args: argparse.Namespace) -> int:
    """``coop trace replay FILE``: exit 0 with the trace's digest, 1 with another, 3 with a checker violation."""
    import msgspec

    from coop_actors.campaign.replay_trace import replay_trace
    from coop_actors.run_text import violations
    from coop_actors.trace.text import TEXT

    r = replay_trace(args.file)
    s = r.summary
    found = violations(s)
    code = EXIT_VIOLATIONS if found else EXIT_OK if r.same else EXIT_FAILED
    d = r.diverged
    out: dict[str, Any] = {
        "file": args.file,
        "wall_clock": r.wall_clock,
        "ticks": s.ticks,
        "recorded_ticks": r.recorded_ticks,
        "outcome": s.outcome,
        "digest": s.trace_digest,
        "recorded_digest": r.recorded_digest,
        "same": r.same,
        "diverged": None if d is None else {"tick": d[0], "creature": d[1], "field": d[2]},
        "violations": found,
        "late": s.checks.rf_delivery.late_count,
        "cut_at": r.cut_at,
        **verdict_fields(code),
    }
    if r.cut_at is not None:
        from coop_actors.trace.text import cut_text

        sys.stderr.write(f"coop trace replay: {args.file} is {cut_text(r.cut_at)}; replayed up to it\n")
    if args.json:
        sys.stdout.buffer.write(msgspec.json.encode(out) + b"\n")
    else:
        TEXT["replay"](out, args)
    return code
