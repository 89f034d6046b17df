"""A kit for driving pure creature brains by hand: personas, observations, and a radio passed message by message."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import pytest

from coop_actors.behaviours import Memory, Output, Persona, decide, initial_memory
from protocol.messages import (
    Command,
    CreatureKind,
    EventKind,
    MoveTo,
    Observation,
    Ping,
    Retrieve,
    RfMsg,
    SenseRequest,
    Sleep,
    VisionResult,
    Wakeup,
)

RUN = "t1"

Vision = Callable[[str, SenseRequest], VisionResult]
Drop = Callable[[RfMsg, str], bool]


def persona(name: str = "R1", kind: CreatureKind = "retriever", **kw: Any) -> Persona:
    """A persona with test-friendly defaults (an arm long enough to reach past the body)."""
    fields: dict[str, Any] = {"inc": 0, "seed": 7, "radius": 10.0, "arm_length": 20.0, "has_vision": kind == "beacon"}
    fields.update(kw)
    return Persona(run=RUN, name=name, kind=kind, **fields)


def obs(tick: int, x: int = 0, y: int = 0, **kw: Any) -> Observation:
    """An observation from the world for one tick."""
    return Observation(run=RUN, sender="world", inc=0, seq=tick, tick=tick, x=x, y=y, heading=0, speed=0, **kw)


def ping(angle: int, distance: int = 15) -> Ping:
    """A proximity reading."""
    return Ping(angle=angle, distance=distance)


def retrieve(creature: str, obj: str, tick: int = 0) -> Retrieve:
    """An operator :retrieve command."""
    return Retrieve(run=RUN, sender="world", inc=0, seq=0, tick=tick, creature=creature, object=obj)


def move_cmd(creature: str, x: int, y: int, tick: int = 0) -> MoveTo:
    """An operator directed-move command."""
    return MoveTo(run=RUN, sender="world", inc=0, seq=0, tick=tick, creature=creature, x=x, y=y)


def sleep_cmd(creature: str) -> Sleep:
    """An operator sleep command."""
    return Sleep(run=RUN, sender="world", inc=0, seq=0, tick=0, creature=creature)


def wakeup_cmd(creature: str) -> Wakeup:
    """An operator wakeup command."""
    return Wakeup(run=RUN, sender="world", inc=0, seq=0, tick=0, creature=creature)


class Creature:
    """One brain with its memory and a body the test places (and optionally moves)."""

    def __init__(self, p: Persona, x: int = 0, y: int = 0, memory: Memory | None = None) -> None:
        self.p = p
        self.x, self.y = x, y
        self.memory = memory if memory is not None else initial_memory(p)
        self.last: Output | None = None
        self.outputs: list[Output] = []
        self.commands: list[Command] = []
        self.ping: Ping | None = None
        self.holding: str | None = None
        self.moved = False

    @property
    def name(self) -> str:
        return self.p.name

    def step(
        self, o: Observation, inbox: Sequence[RfMsg] = (), roster: Sequence[str] = (), budget: int = 4000
    ) -> Output:
        out, self.memory = decide(o, list(inbox), list(roster) or [self.name], self.memory, self.p, budget)
        self.last = out
        self.outputs.append(out)
        return out


class Net:
    """Creatures sharing a broadcast radio with one tick of latency; tests choose vision answers and losses."""

    def __init__(
        self, creatures: list[Creature], vision: Vision | None = None, drop: Drop | None = None, move: bool = False
    ) -> None:
        self.creatures = {c.name: c for c in creatures}
        self.vision = vision
        self.drop = drop
        self.move = move
        self.tick = 0
        self.air: list[RfMsg] = []
        self.log: list[RfMsg] = []

    def roster(self) -> list[str]:
        return sorted(self.creatures)

    def step(self) -> dict[str, Output]:
        outs: dict[str, Output] = {}
        sent: list[RfMsg] = []
        for name in self.roster():
            c = self.creatures[name]
            vision: list[VisionResult] = []
            if c.last is not None and self.vision is not None:
                vision = [self.vision(name, req) for req in c.last.sense]
            o = obs(
                self.tick,
                c.x,
                c.y,
                proximity=c.ping,
                vision=vision,
                commands=c.commands,
                holding=c.holding,
                moved=c.moved,
            )
            c.commands = []
            inbox = [m for m in self.air if m.sender != name and not (self.drop and self.drop(m, name))]
            out = c.step(o, inbox, self.roster())
            outs[name] = out
            sent.extend(out.rf)
            c.moved = False
            if self.move and out.heading is not None and out.speed > 0:
                c.x += round(out.speed * math.cos(math.radians(out.heading)))
                c.y += round(out.speed * math.sin(math.radians(out.heading)))
                c.moved = True
        self.air = sent
        self.log.extend(sent)
        self.tick += 1
        return outs

    def run(self, ticks: int) -> None:
        for _ in range(ticks):
            self.step()

    def events(self, kind: EventKind, creature: str | None = None) -> list[Any]:
        return [
            e
            for c in self.creatures.values()
            for out in c.outputs
            for e in out.events
            if e.kind == kind and (creature is None or e.creature == creature)
        ]

    def sent(self, cls: type, sender: str | None = None) -> list[Any]:
        return [m for m in self.log if isinstance(m, cls) and (sender is None or m.sender == sender)]


class Kit:
    """The helpers, gathered for tests (test files are not importable modules here)."""

    RUN = RUN
    persona = staticmethod(persona)
    obs = staticmethod(obs)
    ping = staticmethod(ping)
    retrieve = staticmethod(retrieve)
    move_cmd = staticmethod(move_cmd)
    sleep_cmd = staticmethod(sleep_cmd)
    wakeup_cmd = staticmethod(wakeup_cmd)
    Creature = Creature
    Net = Net


@pytest.fixture
def kit() -> Kit:
    """Helpers for building brains, observations and a hand-driven radio."""
    return Kit()
