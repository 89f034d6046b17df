"""``python -m coop_actors.trace record|trace ...``: the trace commands without the rest of ``coop``."""

from __future__ import annotations

import argparse
import logging
import sys

from coop_actors.cli import configure_logging
from coop_actors.trace_cli import TRACE_COMMANDS, add_trace_parsers
from protocol.errors import CoopError


def main() -> int:
    """Parse and run one trace command."""
    parser = argparse.ArgumentParser(prog="coop-trace")
    add_trace_parsers(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args()
    child = args.command == "record"
    configure_logging(json_lines=child, level=logging.INFO if child else logging.WARNING)
    try:
        return TRACE_COMMANDS[args.command](args)
    except CoopError as exc:
        sys.stderr.write(f"coop {args.command}: {exc}\n")
        return 1


raise SystemExit(main())
