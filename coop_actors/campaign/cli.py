"""The ``coop faults`` sub-commands (placeholder while the campaign is being built)."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["FAULTS_COMMANDS", "add_faults_parsers"]


def add_faults_parsers(sub: Any) -> None:
    """Register ``coop faults``."""
    p = sub.add_parser("faults", help="fault-injection campaigns")
    p.add_argument("target")
    p.add_argument("rest", nargs=argparse.REMAINDER)


def _faults(args: argparse.Namespace) -> int:
    return 2


FAULTS_COMMANDS = {"faults": _faults}
