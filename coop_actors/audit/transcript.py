"""Everything a run did, as the checkers read it: world frames, acts, RF as sent, injector decisions, observations.

A transcript is built by the in-process engine as the run goes, or read back from a fleet's
trace; the checkers never see anything else, and nothing in it is a creature's word about
itself except where a checker says so (the acts' delivery lists, audited against the injector).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field

from protocol.faults import FaultPlan
from protocol.messages import Act, FaultItem, MsgId, Observation, RfMsg, WorldFrame
from protocol.scenario import Scenario

__all__ = ["Decision", "Transcript", "msg_id"]


def msg_id(msg: RfMsg) -> MsgId:
    return MsgId(msg.sender, msg.inc, msg.seq)


@dataclass(frozen=True, slots=True)
class Decision:
    """One receiver's injector decision about one message, as the receiver recorded it."""

    receiver: str
    receiver_inc: int
    item: FaultItem


@dataclass(slots=True)
class Transcript:
    """One run, tick by tick; ``frames[t]`` is the world after tick t was stepped."""

    scenario: Scenario
    seed: int
    frames: dict[int, WorldFrame] = field(default_factory=dict)
    acts: dict[int, dict[str, Act]] = field(default_factory=dict)  # tick -> creature -> the act applied
    rf: list[RfMsg] = field(default_factory=list)  # every RF message as its sender sent it, in send order
    decisions: list[Decision] = field(default_factory=list)
    obs: dict[tuple[str, int], Observation] = field(default_factory=dict)  # (creature, tick) -> what it sensed
    restarts: dict[tuple[str, int], int] = field(default_factory=dict)  # (creature, new inc) -> tick it restarted
    rosters: dict[int, list[str]] = field(default_factory=dict)  # tick -> the creatures its tick message named
    wall_clock: bool = False  # a realtime run: a creature acts on the newest tick, so a copy may come late

    @property
    def plan(self) -> FaultPlan:
        return self.scenario.faults

    @property
    def last_tick(self) -> int:
        return max(self.frames, default=0)

    def add_act(self, act: Act) -> None:
        self.acts.setdefault(act.tick, {})[act.sender] = act

    def all_acts(self) -> Iterator[Act]:
        for t in sorted(self.acts):
            for name in sorted(self.acts[t]):
                yield self.acts[t][name]

    def by_id(self) -> dict[MsgId, RfMsg]:
        """Every message sent, by its id."""
        return {msg_id(m): m for m in self.rf}

    def deliveries(self) -> dict[tuple[str, MsgId], list[int]]:
        """(receiver, message id) -> the ticks its brain was handed a copy, from the acts."""
        out: dict[tuple[str, MsgId], list[int]] = {}
        for act in self.all_acts():
            for mid in act.delivered:
                out.setdefault((act.sender, mid), []).append(act.tick)
        return out

    def frame_before(self, t: int) -> WorldFrame | None:
        """The world as it stood when tick t began (the frame of t - 1), if recorded."""
        return self.frames.get(t - 1)
