"""What the world keeps of each creature, and the shape of one tick as it leaves (plain data)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

from protocol.faults import FaultPlan
from protocol.messages import Act, Counters, Event, Observation, Tick
from world_service.state import WorldState

__all__ = ["Member", "Stepped", "TickOut"]


class TickOut(NamedTuple):
    """One tick as the world sends it: the tick every creature hears, and each target's observation (its own key)."""

    tick: Tick
    obs: dict[str, Observation]


class Stepped(NamedTuple):
    """A tick just stepped, as its frame needs it: the state the step left, the acts, the events, a new plan."""

    tick: int
    state: WorldState
    actions: dict[str, Act]
    events: list[Event]
    live: FaultPlan | None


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
