"""The envelope every message carries, and the id naming one message."""

from __future__ import annotations

from msgspec import Struct

from protocol.wire import Name, RunId, UInt16, UInt32

__all__ = ["Msg", "MsgId"]


class Msg(Struct, frozen=True, tag=True, omit_defaults=True):
    """The envelope every message carries."""

    run: RunId
    sender: Name
    inc: UInt16
    seq: UInt32
    tick: UInt32


class MsgId(Struct, frozen=True, array_like=True):
    """Names one message: who sent it, in which incarnation, with which seq."""

    sender: Name
    inc: UInt16
    seq: UInt32

    def __str__(self) -> str:
        return f"{self.sender}.{self.inc}.{self.seq}"
