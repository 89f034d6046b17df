"""The trace's layout: which key decodes how, one topic per message kind, chunk groups, schemas, trace time."""

from __future__ import annotations

from functools import cache
from typing import Any, get_args

import msgspec

from protocol.codec import act_codec, obs_codec, proc_codec, rf_codec, tick_codec, trace_codec
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import (
    Act,
    Bye,
    FaultDecisions,
    Hello,
    Msg,
    Observation,
    ProcDone,
    ProcRequest,
    RunEnd,
    Tick,
    Verdicts,
    WorldFrame,
)
from protocol.rf import RfMsg

__all__ = [
    "FLUSH_MARK",
    "RF_TYPES",
    "SCENE_TOPIC",
    "SETTLE_TICKS",
    "TICK_NS",
    "TOPIC_TYPES",
    "decode_key",
    "decoder_for",
    "group_of",
    "kind_of",
    "log_time",
    "schema_bytes",
    "tag_of",
    "tick_of_time",
    "topic_of",
]

# One tick is one millisecond of trace time, so Foxglove's timeline reads in ticks and stays deterministic.
TICK_NS = 1_000_000
SCENE_TOPIC = "/world/scene"
FLUSH_MARK = "flushed"  # metadata written after each timed flush of every group: a cut file is whole before it
SETTLE_TICKS = 2  # a flush may come before the last ticks' acts and RF have all reached the recorder

# Every kind of the RF union, taken from the union itself so that a new kind gets its topic (a list kept
# by hand here once missed TaskNote, and the ledger then saw its copies delivered but never sent).
RF_TYPES: tuple[type[Msg], ...] = get_args(RfMsg)


def tag_of(cls: type[Any]) -> str:
    """The struct tag of a message type (its kind on the wire)."""
    return str(cls.__struct_config__.tag)


TOPIC_TYPES: dict[str, type[Msg]] = {
    "/world/tick": Tick,
    "/world/run_end": RunEnd,
    "/world/obs": Observation,
    "/world/frame": WorldFrame,
    "/world/verdicts": Verdicts,
    "/act/hello": Hello,
    "/act/act": Act,
    "/act/bye": Bye,
    "/trace/faults": FaultDecisions,
    "/ctl/proc_req": ProcRequest,
    "/ctl/proc_done": ProcDone,
    **{f"/rf/{tag_of(c)}": c for c in RF_TYPES},
}
_TOPIC_OF_TYPE: dict[type[Any], str] = {cls: topic for topic, cls in TOPIC_TYPES.items()}


def topic_of(msg: Msg) -> str:
    """The trace topic of a message: one per kind."""
    return _TOPIC_OF_TYPE[type(msg)]


def kind_of(topic: str) -> str:
    """The message kind a topic holds (its last path chunk)."""
    return topic.rsplit("/", 1)[-1]


def group_of(topic: str) -> str:
    """Which chunk stream a topic's messages go to, so a reader of one group skips the others' chunks."""
    if topic == SCENE_TOPIC:
        return "scene"
    if topic in ("/world/obs", "/act/act", "/trace/faults"):
        return topic.rsplit("/", 1)[-1]
    if topic.startswith("/rf/"):
        return "rf"
    return "world"


def log_time(tick: int, n: int) -> int:
    """Trace time of the n-th message recorded for a tick."""
    return tick * TICK_NS + min(n, TICK_NS - 1)


def tick_of_time(t: int) -> int:
    """The tick a trace time belongs to."""
    return t // TICK_NS


@cache
def schema_bytes(cls: type[Any]) -> bytes:
    """The JSON Schema of a message type, as the channel's schema data."""
    return msgspec.json.encode(msgspec.json.schema(cls))


@cache
def decoder_for(topic: str) -> msgspec.json.Decoder[Any]:
    """A typed JSON decoder for one topic's messages."""
    return msgspec.json.Decoder(TOPIC_TYPES[topic])


def decode_key(keys: Keys, key: str, data: bytes) -> Msg | None:
    """Decode a payload with its key's codec (DecodeError if invalid); None for keys the trace does not hold."""
    rel = key[len(keys.root) + 1 :] if key.startswith(keys.root + "/") else ""
    parts = rel.split("/")
    run = keys.run_id
    head = parts[0]
    msg: Any
    if head == "world" and parts[1:] == ["tick"]:
        msg = tick_codec.decode(data, run)
    elif head == "world" and len(parts) == 3 and parts[1] == "obs":
        msg = obs_codec.decode(data, run)
        if msg.to is None:
            msg = msgspec.structs.replace(msg, to=parts[2])  # the key names whose observation it is
        elif msg.to != parts[2]:
            raise DecodeError("wrong_receiver", f"obs: observation for {msg.to!r} published under key of {parts[2]!r}")
    elif head == "act" and len(parts) == 2:
        msg = act_codec.decode(data, run, parts[1])
    elif head == "rf" and len(parts) == 3:
        msg = rf_codec.decode(data, run, parts[1])
    elif head == "trace" and len(parts) == 3 and parts[1] == "faults":
        msg = trace_codec.decode(data, run, parts[2])
    elif head == "trace" and parts[1:] == ["world"]:
        msg = trace_codec.decode(data, run)
    elif head == "ctl" and parts[1:] == ["proc"]:
        msg = proc_codec.decode(data, run)
    else:
        return None
    return msg if isinstance(msg, Msg) else None
