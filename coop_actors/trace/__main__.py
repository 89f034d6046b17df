"""``python -m coop_actors.trace record|trace ...``: the trace commands without the rest of ``coop``."""

from __future__ import annotations

import logging

from coop_actors.exits import CoopParser, run_handler
from coop_actors.logs import configure_logging
from coop_actors.roles import ROLE_COMMANDS, add_record_parser
from coop_actors.trace.cli import TRACE_COMMANDS, add_trace_parser


def main() -> int:
    """Parse and run one trace command."""
    parser = CoopParser(prog="coop-trace")
    sub = parser.add_subparsers(dest="command", required=True)
    add_record_parser(sub)
    add_trace_parser(sub)
    args = parser.parse_args()
    child = args.command == "record"
    configure_logging(json_lines=child, level=logging.INFO if child else logging.WARNING)
    handlers = {"record": ROLE_COMMANDS["record"], **TRACE_COMMANDS}
    return run_handler(handlers[args.command], args)


raise SystemExit(main())
