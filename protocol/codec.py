"""Encoding and decoding: one Decoder per topic, made once and reused.

Decoding checks size, schema and run id, and raises DecodeError with a short reason
(``oversized``, ``malformed``, ``foreign_run``, ``wrong_sender``) the shell counts.
"""

from __future__ import annotations

from typing import Any, Generic, TypeVar

import msgspec

from protocol.errors import DecodeError
from protocol.messages import ActMsg, CmdMsg, Msg, ObsMsg, ProcMsg, RfMsg, TickMsg, TraceMsg

__all__ = [
    "MAX_PAYLOAD",
    "TopicCodec",
    "act_codec",
    "cmd_codec",
    "encode",
    "obs_codec",
    "proc_codec",
    "rf_codec",
    "tick_codec",
    "trace_codec",
]

# A 16-bit radio frame budget would be smaller; this bounds what any key accepts.
MAX_PAYLOAD = 64 * 1024

T = TypeVar("T")

_encoder = msgspec.msgpack.Encoder()


def encode(msg: Any) -> bytes:
    """Encode any message to msgpack bytes."""
    return _encoder.encode(msg)


class TopicCodec(Generic[T]):
    """Decoder for one topic's union, with the run-id check every receiver needs."""

    __slots__ = ("_decoder", "max_payload", "topic")

    def __init__(self, topic: str, union: Any, max_payload: int = MAX_PAYLOAD) -> None:
        self.topic = topic
        self._decoder: msgspec.msgpack.Decoder[T] = msgspec.msgpack.Decoder(union)
        self.max_payload = max_payload

    def decode(self, data: bytes, run_id: str, sender: str | None = None) -> T:
        """Decode data, or raise DecodeError naming what was wrong."""
        if len(data) > self.max_payload:
            raise DecodeError("oversized", f"{self.topic}: payload of {len(data)} bytes exceeds {self.max_payload}")
        try:
            msg = self._decoder.decode(data)
        except msgspec.ValidationError as exc:
            raise DecodeError("malformed", f"{self.topic}: {exc}") from None
        except msgspec.DecodeError as exc:
            raise DecodeError("malformed", f"{self.topic}: {exc}") from None
        if isinstance(msg, Msg):
            if msg.run != run_id:
                raise DecodeError("foreign_run", f"{self.topic}: run {msg.run!r} is not this run {run_id!r}")
            if sender is not None and msg.sender != sender:
                raise DecodeError(
                    "wrong_sender", f"{self.topic}: sender {msg.sender!r} published under key of {sender!r}"
                )
        return msg


rf_codec: TopicCodec[RfMsg] = TopicCodec("rf", RfMsg, max_payload=4096)
tick_codec: TopicCodec[TickMsg] = TopicCodec("tick", TickMsg)
obs_codec: TopicCodec[ObsMsg] = TopicCodec("obs", ObsMsg)
act_codec: TopicCodec[ActMsg] = TopicCodec("act", ActMsg)
cmd_codec: TopicCodec[CmdMsg] = TopicCodec("cmd", CmdMsg, max_payload=4096)
proc_codec: TopicCodec[ProcMsg] = TopicCodec("proc", ProcMsg, max_payload=4096)
trace_codec: TopicCodec[TraceMsg] = TopicCodec("trace", TraceMsg, max_payload=4 * MAX_PAYLOAD)
