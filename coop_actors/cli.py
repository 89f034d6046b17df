"""The ``coop`` command line: which sub-command runs, with which logging; each sub-command lives in its own module."""

from __future__ import annotations

import argparse
import logging
import sys
from collections.abc import Sequence
from typing import Any

from coop_actors import CHILD_ROLES
from coop_actors.exits import CoopParser, Handler, run_handler
from coop_actors.logs import configure_logging
from coop_actors.roles import ROLE_COMMANDS, add_record_parser, add_role_parsers, preload

__all__ = ["build_parser", "main"]


def _add_fork_server_parser(sub: Any) -> None:
    fork = sub.add_parser(
        "fork-server", description="Fork a fleet's processes from one pre-imported process (the launcher's)."
    )
    fork.add_argument("--parent", type=int, required=True, help="the launcher's pid: the server dies with it")
    fork.add_argument("--label", default="", help="what the server serves (for ps)")


def _cmd_fork_server(args: argparse.Namespace) -> int:
    from coop_actors.forkserver import serve

    # A forked child runs `coop ARGV` as an exec'd one would: this main, handed over so the server needs no CLI.
    return serve(args.parent, main, preload)


def build_parser(children_only: bool = False) -> argparse.ArgumentParser:
    """The whole command line; with children_only, just the roles the launcher starts (they start often)."""
    parser = CoopParser(prog="coop", description="Creature Co-op: a robot co-op as real processes over a Zenoh RF bus.")
    sub = parser.add_subparsers(dest="command", required=True)
    if not children_only:
        from coop_actors.run_cli import add_run_parser

        add_run_parser(sub)
    add_role_parsers(sub)
    _add_fork_server_parser(sub)
    add_record_parser(sub)
    if children_only:
        return parser
    from coop_actors.bench_cli import add_bench_parser
    from coop_actors.campaign.cli import add_faults_parsers
    from coop_actors.join import add_join_parser
    from coop_actors.keys import add_keys_parser
    from coop_actors.operator import add_operator_parsers
    from coop_actors.trace.cli import add_trace_parser
    from coop_actors.view.cli import add_view_parser

    add_trace_parser(sub)
    add_operator_parsers(sub)
    add_view_parser(sub)
    add_faults_parsers(sub)
    add_keys_parser(sub)
    add_join_parser(sub)
    add_bench_parser(sub)
    _hide_launchers_verbs(sub)
    return parser


def _hide_launchers_verbs(sub: Any) -> None:
    """List only the user's verbs in usage and errors; the launcher's (added without help) still parse."""
    sub.metavar = "{" + ",".join(name for name in sub.choices if name not in CHILD_ROLES) + "}"


def _handlers(children_only: bool) -> dict[str, Handler]:
    handlers: dict[str, Handler] = {**ROLE_COMMANDS, "fork-server": _cmd_fork_server}
    if children_only:
        return handlers
    from coop_actors.bench_cli import BENCH_COMMANDS
    from coop_actors.campaign.cli import FAULTS_COMMANDS
    from coop_actors.join import JOIN_COMMANDS
    from coop_actors.keys import KEYS_COMMANDS
    from coop_actors.operator import OPERATOR_COMMANDS
    from coop_actors.run_cli import RUN_COMMANDS
    from coop_actors.trace.cli import TRACE_COMMANDS
    from coop_actors.view.cli import VIEW_COMMANDS

    return {
        **handlers,
        **RUN_COMMANDS,
        **TRACE_COMMANDS,
        **OPERATOR_COMMANDS,
        **VIEW_COMMANDS,
        **FAULTS_COMMANDS,
        **KEYS_COMMANDS,
        **JOIN_COMMANDS,
        **BENCH_COMMANDS,
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Run one ``coop`` command; its exit code."""
    argv = list(sys.argv[1:] if argv is None else argv)
    # A fleet starts dozens of children: they skip building the run, trace, operator and campaign parsers.
    child = bool(argv) and argv[0] in CHILD_ROLES
    args = build_parser(children_only=child).parse_args(argv)
    # Children log JSON lines to stderr and never draw on a terminal.
    configure_logging(json_lines=child, level=logging.INFO if child else logging.WARNING)
    return run_handler(_handlers(children_only=child)[args.command], args)
