"""What the world keeps of each creature, and the shape of one tick as it leaves (plain data)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from protocol.messages import Counters, Observation, Tick

__all__ = ["Member", "TickOut"]


class TickOut(NamedTuple):
    """One tick as the world sends it: the tick every creature hears, and each target's observation (its own key)."""

    tick: Tick
    obs: dict[str, Observation]


@dataclass(slots=True)
class Member:
    """What the world knows of one creature: its incarnation, whether it is here, its counters."""

    name: str
    kind: str
    inc: int
    alive: bool = True
    joined: bool = False
    pid: int = 0
    counters: Counters = field(default_factory=Counters)
    missed: int = 0
    rf_count: int = 0
    asleep: bool = False
    killing: bool = False
    acted: int = 0  # the last tick whose act (or late act's events) the world took
