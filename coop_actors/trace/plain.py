"""Trace values as short text: a fault plan in ``coop run``'s notation, an act, a body or an event as key=value."""

from __future__ import annotations

from typing import Any

import msgspec

from protocol.faults import FaultPlan, LinkPhase
from protocol.notation import (
    format_kill,
    format_kind,
    format_partition,
    format_probability,
    format_radio,
    format_range,
)

__all__ = ["faults_text", "value_text"]

_EMPTY: tuple[Any, ...] = (None, "", [], {}, ())  # values a record leaves unset


def _phase(p: LinkPhase) -> str:
    """A live change as the faults_changed event words it."""
    return (
        f"from t={p.start}: loss={format_probability(p.loss)} latency={format_range(*p.latency)} "
        f"dup={format_probability(p.dup)} reorder={format_probability(p.reorder)}"
    )


def faults_text(data: dict[str, Any]) -> str:
    """A recorded fault plan as the options of ``coop run`` that give it ("none" for no faults)."""
    try:
        plan = msgspec.convert(data, FaultPlan)
    except msgspec.ValidationError:  # a trace of another version: its fields as they are
        return " ".join(f"{k}={value_text(v)}" for k, v in data.items() if v not in _EMPTY) or "none"
    default = FaultPlan()
    words: list[str] = []
    for name in ("loss", "dup", "reorder"):
        value = getattr(plan, name)
        if value != getattr(default, name):
            words.append(f"--{name} {format_probability(value)}")
    if plan.latency != default.latency:
        words.append(f"--latency {format_range(*plan.latency)}")
    if plan.radio.on:
        words.append(f"--radio {format_radio(plan.radio)}")
    words += [f"--kind {format_kind(kind, link)}" for kind, link in plan.kinds.items()]
    words += [f"--partition {format_partition(p)}" for p in plan.partitions]
    words += [f"--kill {format_kill(k)}" for k in plan.kills]
    words += [f"(live {_phase(p)})" for p in plan.phases]
    known = {"loss", "dup", "reorder", "latency", "radio", "kinds", "partitions", "kills", "phases"}
    for name in plan.__struct_fields__:
        if name not in known and getattr(plan, name) != getattr(default, name):
            words.append(f"{name}={value_text(msgspec.to_builtins(getattr(plan, name)))}")
    return " ".join(words) or "none"


def value_text(v: Any) -> str:
    """A value of a trace row as text: a message id as s.inc.seq, a record as its set key=value pairs."""
    if isinstance(v, dict):
        return " ".join(f"{k}={value_text(x)}" for k, x in v.items() if x not in _EMPTY) or "-"
    if isinstance(v, list | tuple):
        if len(v) == 3 and isinstance(v[0], str) and all(isinstance(x, int) for x in v[1:]):
            return ".".join(str(x) for x in v)  # a message id (sender, incarnation, sequence)
        if len(v) == 2 and all(isinstance(x, int | float) for x in v):
            return f"({v[0]}, {v[1]})"
        return "; ".join(value_text(x) for x in v) or "none"
    return str(v)
