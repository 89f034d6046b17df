"""What a creature remembers between ticks: obstacle notes, its task, help episodes, relays and replies."""

from __future__ import annotations

import msgspec
from msgspec import Struct

from coop_actors.behaviours.persona import Persona
from protocol.messages import MsgId, RfMsg

__all__ = [
    "Answer",
    "Claim",
    "Mark",
    "Memory",
    "Note",
    "Relay",
    "Rescue",
    "Task",
    "initial_memory",
    "trim_memory",
]


class Note(Struct, frozen=True, array_like=True):
    """One obstacle sensing: the UNKNOWN token, where the creature was, and the obstacle's estimated point."""

    token: str
    x: int
    y: int
    ox: int
    oy: int


class Mark(Struct, frozen=True, array_like=True):
    """One distance-and-time record of an unobstructed :move-to."""

    dist: float
    tick: int


class Task(Struct, frozen=True):
    """The current retrieval ("retrieve"/"help") or directed move ("move") and its Table 2 data."""

    kind: str
    started: int
    old: tuple[int, int]
    object: str | None = None
    target: tuple[int, int] | None = None
    goal: tuple[int, int] | None = None  # a move's destination
    phase: str = ""
    grasped: bool = False
    grasp_tick: int = -1
    usurped_until: int = -1
    refusals: int = 0
    locate_key: int = -1
    located_tick: int = -1
    next_locate: int = 0
    locate_fails: int = 0
    helping: str | None = None
    help_inc: int = 0
    help_episode: int = 0
    help_cause: MsgId | None = None
    progress_tick: int = -1
    done_sent: bool = False


class Rescue(Struct, frozen=True):
    """The stuck creature's side of one help episode: blocking-obstacles and help-is-on-the-way."""

    episode: int
    x: int
    y: int
    request_id: MsgId
    request_tick: int
    dist: float = 0.0
    resends: int = 0
    helper: str | None = None
    confirm_cause: MsgId | None = None
    progress_tick: int = -1


class Claim(Struct, frozen=True):
    """A free retriever's offer to help, waiting for the requester's confirm."""

    requester: str
    requester_inc: int
    episode: int
    request_id: MsgId
    x: int
    y: int
    heard: tuple[int, int]
    tick: int
    sends: int = 1
    tow: str | None = None


class Relay(Struct, frozen=True):
    """One locate request this creature carries: its own (upstream None) or one it was asked to pass on."""

    key: int
    origin: str
    upstream: str | None
    upstream_ids: list[MsgId]
    object: str | None
    at: tuple[int, int] | None
    visited: list[str]
    hops: int
    state: str  # "sense" (vision queued), "sensing" (answer due), "waiting" (a hop asked)
    started: int
    link: MsgId | None = None  # the first attempt a retried request pointed at
    sense_tries: int = 0
    to: str | None = None
    hop_first: MsgId | None = None
    tries: int = 0
    sent_tick: int = -1
    attempts: list[MsgId] = []
    current: list[MsgId] = []
    obstructed: list[str] = []
    blocked: bool = False
    exclude: str | None = None


class Answer(Struct, frozen=True):
    """A reply already sent, kept a while so a retried request gets it again."""

    upstream: str
    upstream_ids: list[MsgId]
    tick: int
    found: bool
    object: str | None
    x: int
    y: int
    by: str | None
    hops: int
    reason: str


class Memory(Struct, frozen=True):
    """Everything a creature remembers between ticks (measured against its state budget)."""

    next_seq: int = 0
    asleep: bool = False
    seen: list[MsgId] = []
    deferred: list[RfMsg] = []
    notes: list[Note] = []
    sensings: int = 0
    task: Task | None = None
    marks: list[Mark] = []
    marks_target: tuple[int, int] | None = None
    last_move_to: int = -1000
    episodes: int = 0
    help_requests: int = 0
    rescue: Rescue | None = None
    claim: Claim | None = None
    relays: list[Relay] = []
    answers: list[Answer] = []
    next_key: int = 0
    sensing: int = -1
    wander_dir: int = 0
    wander_tick: int = -1000
    chirp_tick: int = -1000


def initial_memory(persona: Persona) -> Memory:
    """The memory of a freshly started incarnation."""
    return Memory()


def trim_memory(memory: Memory) -> Memory:
    """Shrink memory deterministically: drop the oldest half of obstacle notes, ids, relays, replies, deferrals."""
    own = [r for r in memory.relays if r.upstream is None]
    others = [r for r in memory.relays if r.upstream is not None]
    return msgspec.structs.replace(
        memory,
        notes=memory.notes[len(memory.notes) // 2 :],
        seen=memory.seen[len(memory.seen) // 2 :],
        deferred=memory.deferred[len(memory.deferred) // 2 :],
        marks=memory.marks[len(memory.marks) // 2 :],
        relays=own + others[len(others) // 2 :],
        answers=memory.answers[len(memory.answers) // 2 :],
    )
