"""What a creature remembers between ticks: obstacle notes, its task, help episodes, relays and replies."""

from __future__ import annotations

from typing import TypeVar

import msgspec
from msgspec import Struct

from coop_actors.behaviours.persona import Persona
from coop_actors.behaviours.tunables import KEEP_SEEN
from protocol.messages import MsgId, RfMsg

__all__ = [
    "Answer",
    "Claim",
    "Entry",
    "Mark",
    "Memory",
    "Nav",
    "Note",
    "Relay",
    "Rescue",
    "Task",
    "Watch",
    "initial_memory",
    "trim_memory",
]

T = TypeVar("T")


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
    help_at: tuple[int, int] | None = None  # where the helped creature said the obstacle was
    held: bool = False  # the last answer saw the target in some creature's arm: row 4's object-usurped
    owner: str | None = None  # an operator task adopted from a silent carrier: the creature it was given to
    given: int = -1  # an adopted task: the tick the operator gave it (with owner, what names it)
    tow_offset: tuple[int, int] | None = None  # from this creature to its tow's centre, taken at the grasp
    spare: str | None = None  # a help: what the helped creature tows or goes for, never taken for the obstacle
    rerouted: bool = False  # a help that turned, once, to clear what blocked the helper on its way out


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
    held: bool = False


class Watch(Struct, frozen=True, array_like=True):
    """A peer's operator task, as its notes told it: what it is, who carries it, when it was last heard."""

    owner: str
    given: int
    carrier: str
    task: str
    object: str | None
    home: tuple[int, int]
    goal: tuple[int, int]
    heard: int
    at: tuple[int, int] | None = None


class Entry(Struct, frozen=True, array_like=True, omit_defaults=True):
    """One thing the map knows: an object (named) or an unnamed ring return, where, how big, seen when and by whom."""

    name: str | None
    x: int
    y: int
    r: int
    seen: int
    by: str
    src: MsgId | None = None  # the message it came from; None: the creature's own knowledge
    gone: bool = False  # a tombstone: known not to be at (x, y) since `seen`


class Nav(Struct, frozen=True, array_like=True, omit_defaults=True):
    """A map-guided creature's navigation memory: the map, the path it follows, and what its arm holds."""

    entries: list[Entry] = []
    path: list[tuple[int, int]] = []  # waypoints still to reach, nearest first
    goal: tuple[int, int] | None = None  # the target the path leads to
    planned: int = -1000  # the tick of the last plan (or failed plan)
    held: str | None = None  # what the arm held at the last tick, as the map tracks it
    held_from: tuple[int, int] | None = None  # where it was picked up
    held_off: tuple[int, int] = (0, 0)  # from the creature to the tow's centre
    held_kind: str = ""  # the task it was grasped for
    no_path: bool = False  # the last plan found no way round what the map knows
    replans: int = 0  # plans made for this goal since a waypoint was last reached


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
    detour: tuple[int, int] | None = None  # a waypoint beside the way, taken when help did not free it
    detour_tick: int = -1000
    detours: int = 0
    help_failed: bool = False  # the last helper could not clear the way: step aside before asking again
    watch: list[Watch] = []  # peers' operator tasks (the handover protocol)
    note_tick: int = -1000  # when this creature last sent its own task's note
    done_notes: list[tuple[str, int, str]] = []  # (owner, given, task) just ended: said done again next ticks
    ended: list[tuple[str, int]] = []  # the operator tasks this creature ended, newest last (a note of one is stale)
    seers: list[str] = []  # creatures heard to have vision (a locate answered by their own eyes), newest last
    nav: Nav | None = None  # navigation = "map": the space map and the path it guides (None: the paper's co-op)


def initial_memory(persona: Persona) -> Memory:
    """The memory of a freshly started incarnation."""
    return Memory()


def _newer_half(items: list[T]) -> list[T]:
    """The newer half of a list, oldest first: the older half (rounded up) is dropped, so one item goes too."""
    return items[(len(items) + 1) // 2 :]


def trim_memory(memory: Memory) -> Memory:
    """Drop the oldest memories, least needed first: one pass trims the first group that has anything left.

    The groups, in order: radio bookkeeping (ids kept to suppress duplicates, replies kept to repair a
    lost one); what others asked (the waiting inbox, relays carried for others); the space map's older half
    and its path; the creature's own senses (obstacle notes, distance marks, who has vision); its own locate
    requests (all at once: a task whose locate is forgotten asks again); a claim not yet confirmed (the
    requester re-broadcasts); and last the KEEP_SEEN newest ids the first group spared. Each pass drops
    the older half of each list in its group. With nothing left to drop the memory comes back as it is;
    it then holds only counters, flags, the task and a help episode, which fit the smallest state budget.
    """
    m = memory
    if len(m.seen) > KEEP_SEEN or m.answers:
        # The newest ids stay to the last: a duplicate arrives within a latency of its first copy, and
        # without them it would be handled twice (the duplicates checker catches exactly that).
        seen = m.seen[-max(KEEP_SEEN, len(_newer_half(m.seen))) :] if m.seen else []
        return msgspec.structs.replace(m, seen=seen, answers=_newer_half(m.answers))
    others = [r.key for r in m.relays if r.upstream is not None]
    if m.deferred or others:
        kept: list[int] = _newer_half(others)
        gone = set(others) - set(kept)
        return _without_relays(msgspec.structs.replace(m, deferred=_newer_half(m.deferred)), gone)
    if m.nav is not None and (m.nav.entries or m.nav.path):
        # The map is a help, not a need: its older half goes before the creature's own senses, and the path
        # planned on it goes too (the next tick plans again on what is left).
        entries = _newer_half(sorted(m.nav.entries, key=lambda e: e.seen))
        return msgspec.structs.replace(m, nav=msgspec.structs.replace(m.nav, entries=entries, path=[], goal=None))
    if m.notes or m.marks or m.watch or m.seers:
        return msgspec.structs.replace(
            m,
            notes=_newer_half(m.notes),
            marks=_newer_half(m.marks),
            watch=_newer_half(m.watch),
            seers=_newer_half(m.seers),
        )
    if m.relays:
        return _without_relays(m, {r.key for r in m.relays})
    if m.claim is not None:
        return msgspec.structs.replace(m, claim=None)
    if m.seen:
        return msgspec.structs.replace(m, seen=_newer_half(m.seen))
    return m


def _without_relays(m: Memory, keys: set[int]) -> Memory:
    """Forget some relays, and every pointer to them: the vision answer awaited, the task's own locate."""
    task = m.task
    if task is not None and task.locate_key in keys:
        task = msgspec.structs.replace(task, locate_key=-1)
    return msgspec.structs.replace(
        m,
        relays=[r for r in m.relays if r.key not in keys],
        sensing=-1 if m.sensing in keys else m.sensing,
        task=task,
    )
