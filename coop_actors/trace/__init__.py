"""Message traces: record a run's bus traffic to MCAP, read it back fast, explain and render it.

Each name below loads its module on first use: every ``coop record`` child and ``coop trace``
command imports this package, and each needs only its own part (mcap, matplotlib load late).
``lost`` and ``render`` are not among them: they are the names of their modules too.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from coop_actors._lazy import lazy_exports

if TYPE_CHECKING:
    from coop_actors.trace.explain import diff, why
    from coop_actors.trace.query import info, show
    from coop_actors.trace.reader import TraceError, TraceReader
    from coop_actors.trace.recorder import RecorderOptions, run_recorder
    from coop_actors.trace.rows import descendants
    from coop_actors.trace.writer import TraceWriter

__all__ = [
    "RecorderOptions",
    "TraceError",
    "TraceReader",
    "TraceWriter",
    "descendants",
    "diff",
    "info",
    "run_recorder",
    "show",
    "why",
]

_HOMES = {
    "RecorderOptions": "recorder",
    "TraceError": "reader",
    "TraceReader": "reader",
    "TraceWriter": "writer",
    "descendants": "rows",
    "diff": "explain",
    "info": "query",
    "run_recorder": "recorder",
    "show": "query",
    "why": "explain",
}


__getattr__ = lazy_exports(__name__, _HOMES)
