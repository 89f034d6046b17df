"""What ``show``, ``lost`` and ``why`` share: a message's addressee and row, and the causal chain below a message."""

from __future__ import annotations

from typing import Any

import msgspec

from coop_actors.trace.channels import tag_of
from coop_actors.trace.load import msg_id, rf_messages
from coop_actors.trace.reader import TraceReader
from protocol.messages import RfMsg

__all__ = ["Row", "addressee", "cause_of", "descendants", "describe_rf", "rf_row"]

Row = dict[str, Any]


def addressee(m: RfMsg) -> str | None:
    """Whom a message is for (None: everyone)."""
    to = getattr(m, "to", None)
    if to is None:
        to = getattr(m, "helper", None)
    return str(to) if to is not None else None


def describe_rf(m: RfMsg) -> str:
    """The fields of an RF message worth a glance, as text."""
    skip = {"run", "sender", "inc", "seq", "tick", "to", "cause", "visited"}
    parts = []
    for name in m.__struct_fields__:
        if name in skip:
            continue
        v = getattr(m, name)
        if v is None or v == "" or v == []:
            continue
        parts.append(f"{name}={v}")
    cause = getattr(m, "cause", None)
    if cause is not None:
        parts.append(f"cause={cause}")
    return " ".join(parts)


def rf_row(t: int, m: RfMsg) -> Row:
    """One show line for an RF message."""
    kind = tag_of(type(m))
    to = addressee(m)
    cause = getattr(m, "cause", None)
    return {
        "tick": m.tick,
        "t": t,
        "kind": kind,
        "id": msg_id(m),
        "sender": m.sender,
        "to": to,
        "cause": str(cause) if cause is not None else None,
        "text": f"{m.sender} -> {to or '*'} {kind} {msg_id(m)} {describe_rf(m)}".rstrip(),
        "msg": msgspec.to_builtins(m),
    }


def cause_of(m: RfMsg) -> str | None:
    c = getattr(m, "cause", None)
    return str(c) if c is not None else None


def descendants(reader: TraceReader, root: str) -> set[str]:
    """The id root and every message whose cause is in the set, recursively."""
    children: dict[str, list[str]] = {}
    for _t, m in rf_messages(reader):
        c = cause_of(m)
        if c is not None:
            children.setdefault(c, []).append(msg_id(m))
    out, todo = {root}, [root]
    while todo:
        for child in children.get(todo.pop(), []):
            if child not in out:
                out.add(child)
                todo.append(child)
    return out
