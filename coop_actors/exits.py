"""The exit codes of every ``coop`` command, the parser that reports bad usage, and how errors become codes."""

from __future__ import annotations

import argparse
import re
import sys
from collections.abc import Callable
from typing import NoReturn

from protocol.errors import CoopError, ScenarioError

__all__ = [
    "EXIT_FAILED",
    "EXIT_OK",
    "EXIT_USAGE",
    "EXIT_VIOLATIONS",
    "VERDICTS",
    "CoopParser",
    "Handler",
    "exit_code",
    "one_line",
    "run_handler",
    "verdict_fields",
]

# The table the README states: 0 done and clean, 1 a task not done (or the command could not finish),
# 2 bad usage or input, 3 a checker reported a violation (it wins over 1: a bug outranks a failure).
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_VIOLATIONS = 0, 1, 2, 3
VERDICTS = {EXIT_OK: "clean", EXIT_FAILED: "failed", EXIT_USAGE: "usage", EXIT_VIOLATIONS: "violations"}
Handler = Callable[[argparse.Namespace], int]


def exit_code(*, failed: bool, violations: bool) -> int:
    """The code of a verdict: violations win over a failure, which wins over a clean end."""
    return EXIT_VIOLATIONS if violations else EXIT_FAILED if failed else EXIT_OK


def verdict_fields(code: int) -> dict[str, int | str]:
    """The fields a ``--json`` document carries its verdict in."""
    return {"exit_code": code, "verdict": VERDICTS[code]}


def one_line(text: object) -> str:
    """An error message on one line (a Zenoh error's Rust source location dropped: it tells a user nothing)."""
    lines = [s.strip() for s in str(text).splitlines() if s.strip()]
    return re.sub(r"\s+at /\S+\.rs:\d+\.?", "", "; ".join(lines)).strip()


_TYPES = {"int": "a whole number", "float": "a number"}


class CoopParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, exit 2 (the usage is one --help away)."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USAGE, f"{self.prog}: {_plain(message)}\n")


def _plain(message: str) -> str:
    """argparse's message in the CLI's own words: the option first, what is wrong with its value after."""
    m = re.fullmatch(r"argument (?:\S+/)?(\S+): invalid (\w+) value: (.*)", message)
    if m and m.group(2) in _TYPES:
        return f"{m.group(1)}: {m.group(3)} is not {_TYPES[m.group(2)]}"
    m = re.fullmatch(r"argument (\S+): invalid choice: (\S+) \(choose from (.*)\)", message)
    if m:
        name, value, choices = m.groups()
        if name.startswith("{"):  # a verb slot: its metavar lists the user's verbs (the launcher's are left out)
            return f"{value} is not one of {name.strip('{}').replace(',', ', ')}"
        return f"{name}: {value} is not one of {choices.replace(chr(39), '')}"
    return message.removeprefix("argument ")


def run_handler(handler: Handler, args: argparse.Namespace) -> int:
    """Run one command: a bad setting exits 2 and any other project error 1, each with one line on stderr."""
    try:
        return handler(args)
    except ScenarioError as exc:
        sys.stderr.write(f"coop {args.command}: {one_line(exc)}\n")
        return EXIT_USAGE
    except CoopError as exc:
        sys.stderr.write(f"coop {args.command}: {one_line(exc)}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_FAILED
