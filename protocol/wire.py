"""16-bit-style wire value types: what a creature may ever see."""

from __future__ import annotations

from typing import Annotated

from msgspec import Meta

__all__ = [
    "MAX_NAME",
    "Degrees",
    "Int16",
    "Name",
    "RunId",
    "UInt16",
    "UInt32",
    "to_degrees",
    "to_int16",
]

Int16 = Annotated[int, Meta(ge=-32768, le=32767)]
UInt16 = Annotated[int, Meta(ge=0, le=65535)]
UInt32 = Annotated[int, Meta(ge=0, le=4294967295)]
Degrees = Annotated[int, Meta(ge=0, le=359)]
MAX_NAME = 24
Name = Annotated[str, Meta(pattern=r"^[A-Za-z][A-Za-z0-9_]{0,23}$")]
RunId = Annotated[str, Meta(pattern=r"^[a-z0-9][a-z0-9-]{0,39}$")]


def to_int16(value: float) -> int:
    """Round a world value to the nearest int16, saturating at the bounds."""
    return max(-32768, min(32767, round(value)))


def to_degrees(angle: float) -> int:
    """Normalise an angle in degrees to the wire range 0..359."""
    return round(angle) % 360
