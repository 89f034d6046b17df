"""Message traces: record a run's bus traffic to MCAP, read it back fast, explain and render it."""

from __future__ import annotations

__all__: list[str] = []
