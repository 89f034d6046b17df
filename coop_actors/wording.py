"""Counted nouns in the CLI's sentences: "1 fault", "2 faults"."""

from __future__ import annotations

__all__ = ["count"]


def count(n: int, noun: str, plural: str | None = None) -> str:
    """n and the noun, plural unless n is 1 (plural given for the irregular ones)."""
    return f"{n} {noun if n == 1 else plural or noun + 's'}"
