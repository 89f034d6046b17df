"""The ``coop record`` and ``coop trace VERB FILE`` sub-commands (kept import-light: heavy modules load per command)."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from typing import Any

__all__ = ["TRACE_COMMANDS", "add_trace_parsers", "parse_ticks"]

VERBS = ("info", "show", "lost", "why", "diff", "render")


def parse_ticks(text: str) -> tuple[int, int]:
    """``N``, ``A..B``, ``A..`` or ``..B`` as an inclusive (lo, hi) range of ticks."""
    try:
        if ".." in text:
            a, b = text.split("..", 1)
            lo = int(a) if a else 0
            hi = int(b) if b else 2**32 - 1
        else:
            lo = hi = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not N or A..B") from None
    if lo < 0 or hi < lo:
        raise argparse.ArgumentTypeError(f"{text!r} is an empty range of ticks")
    return lo, hi


def add_trace_parsers(sub: Any) -> None:
    """The ``record`` (started by the launcher) and ``trace`` sub-commands."""
    rec = sub.add_parser("record", help="record a run's bus traffic to MCAP (started by the launcher)")
    rec.add_argument("--run-id", required=True)
    rec.add_argument("--scenario", required=True, help="resolved scenario JSON written by the launcher")
    rec.add_argument("--seed", type=int, required=True)
    rec.add_argument("--connect", action="append", required=True)
    rec.add_argument("--zenoh-config", default=None)
    rec.add_argument("--peer", action="store_true", help="a peer session (the peer bus profile), not a client")
    rec.add_argument("--out", required=True, help="the MCAP file to write")
    rec.add_argument("--no-scene", action="store_true", help="do not write the foxglove.SceneUpdate channel")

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
    p.add_argument("--ticks", type=parse_ticks, default=None, metavar="A..B")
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
    p.add_argument("--ticks", type=parse_ticks, default=None, metavar="A..B")
    p.add_argument("--every", type=int, default=10, metavar="N", help="draw every N-th tick")
    p.add_argument("--out", required=True, metavar="DIR|FILE.gif")
    p.add_argument("--dpi", type=int, default=80)
    for name in VERBS:
        verbs.choices[name].add_argument("--json", action="store_true", help="print one JSON document")


def _cmd_record(args: argparse.Namespace) -> int:
    import asyncio

    from coop_actors.trace.recorder import RecorderOptions, run_recorder

    opts = RecorderOptions(
        args.run_id,
        args.seed,
        args.scenario,
        args.out,
        args.connect,
        args.zenoh_config,
        scenes=not args.no_scene,
        peer=args.peer,
    )
    return asyncio.run(run_recorder(opts))


def _cmd_trace(args: argparse.Namespace) -> int:
    from coop_actors.trace import explain, query, render
    from coop_actors.trace.reader import TraceReader

    with TraceReader(args.file) as r:
        verb = args.verb
        if verb == "info":
            out = query.info(r, scan=args.scan)
        elif verb == "show":
            out = query.show(r, args.creature, args.kind, args.ticks, args.follow)
            if args.limit is not None:
                out["rows"] = out["rows"][: max(0, args.limit)]
        elif verb == "lost":
            out = query.lost(r, args.kind, every=args.all)
        elif verb == "why":
            out = explain.why(r, args.creature, args.tick)
        elif verb == "diff":
            with TraceReader(args.other) as other:
                out = explain.diff(r, other)
        else:
            out = render.render(r, args.out, args.ticks, args.every, dpi=args.dpi)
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
        return 0 if out["same"] else 1
    return 0


TRACE_COMMANDS: dict[str, Callable[[argparse.Namespace], int]] = {"record": _cmd_record, "trace": _cmd_trace}
