"""The exit codes of every ``coop`` command, and how the project's errors become them."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable

from protocol.errors import CoopError, ScenarioError

__all__ = ["EXIT_FAILED", "EXIT_OK", "EXIT_USAGE", "Handler", "run_handler"]

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2
Handler = Callable[[argparse.Namespace], int]


def run_handler(handler: Handler, args: argparse.Namespace) -> int:
    """Run one command: a bad setting exits 2 and any other project error 1, each with one line on stderr."""
    try:
        return handler(args)
    except ScenarioError as exc:
        sys.stderr.write(f"coop {args.command}: {exc}\n")
        return EXIT_USAGE
    except CoopError as exc:
        sys.stderr.write(f"coop {args.command}: {exc}\n")
        return EXIT_FAILED
    except KeyboardInterrupt:
        return EXIT_FAILED
