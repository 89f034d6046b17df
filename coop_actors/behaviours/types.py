"""The brain's data: static persona, remembered state, per-tick output, constants and the tick's working context."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, TypeVar

import msgspec
from msgspec import Struct

from protocol.messages import (
    ArmCommand,
    Chirp,
    Event,
    HelpCancel,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpProgress,
    HelpRequest,
    LocateReply,
    LocateRequest,
    MsgId,
    Observation,
    RfMsg,
    SenseRequest,
)
from protocol.scenario import CHIRP_EVERY, CreatureSpec

__all__ = [
    "Answer",
    "Claim",
    "Ctx",
    "Mark",
    "Memory",
    "Note",
    "Outcome",
    "Output",
    "Persona",
    "Relay",
    "Rescue",
    "Task",
    "initial_memory",
    "msg_id",
    "persona_from_spec",
    "trim_memory",
]

# ---------------------------------------------------------------- constants (the paper's, then ours)

RETRIEVE_SPEED = 5.0  # Table 2's retrieve-speed: the paper's normal speed
STUCK_DISTANCE = 3.0  # "3 distance units" of progress expected ...
STUCK_TIME = 10  # ... over "ten clock ticks"
OBSTACLE_MEMORY = 12  # obstacle-memory is cleared after every 12 sensings
WANDER_EVERY = 25  # ticks between new wander target-directions

RELOCATE_EVERY = 40  # ticks between re-locates of a target that may be moving
LOCATE_RETRY_EVERY = 30  # ticks between locate attempts after a definite failure
LOCATE_ATTEMPTS = 4  # definite failures in a row before a task fails
USURP_TICKS = 20  # ticks a refused grasp keeps the grab row closed
HELP_REFUSALS = 3  # refused grasps after which a helper gives up (the "obstacle" may be the requester's own tow)
HOP_TIMEOUT = 12  # ticks to wait for one hop of the locate chain to answer
HOP_RETRIES = 2  # re-sends of the same hop before it counts as visited
HOP_LIMIT = 12  # longest locate chain
SENSE_TRIES = 3  # vision attempts (e.g. while "moving") before a beacon relays instead
MAX_RELAYS = 16  # locate requests one creature carries at once
MAX_ANSWERS = 16  # recent replies kept to repair a lost one
ANSWER_TTL = 60  # ticks a reply is kept for repair
RELAY_TTL = 600  # ticks after which a relay is abandoned whatever happened

CLAIM_RESEND_EVERY = 8  # ticks between re-sends of an unconfirmed HelpClaim
CLAIM_RESENDS = 3  # re-sends of a HelpClaim before the claimer forgets it
PROGRESS_EVERY = 10  # ticks between a helper's heartbeats
PROGRESS_TIMEOUT = 60  # ticks of helper silence before the requester gives up on it
CLAIM_WAIT = 40  # ticks the requester waits for a claim before re-broadcasting
REQUEST_RESENDS = 3  # re-broadcasts of a HelpRequest before the task fails
MAX_EPISODES = 5  # help episodes per task before "stuck_without_help"

COST_PRECONDITION = 5
COST_MESSAGE = 20
COST_RF_BASE = 10
COST_PING = 30
COST_VISION = 50
COST_COMMAND = 20
BEHAVIOUR_RESERVE = 200  # ops kept back from inbox handling for the tick's own behaviour

MAX_SEEN = 256  # message ids remembered for duplicate suppression
MAX_DEFERRED = 1024  # inbox messages carried over at most
MAX_MARKS = 32  # distance-and-time records kept


class Persona(Struct, frozen=True):
    """What a creature is: fixed for a run, from the scenario."""

    run: str
    name: str
    kind: str
    inc: int
    seed: int
    radius: float
    speed: float = 5.0
    caution_speed: float = 1.0
    range_factor: float = 2.0
    arm_length: float = 8.0
    has_vision: bool = False
    chirp_every: int = CHIRP_EVERY  # a wanderer's ticks between chirps; 0: never


def persona_from_spec(spec: CreatureSpec, run: str, inc: int, seed: int) -> Persona:
    """Build a creature's persona from its scenario entry."""
    return Persona(
        run=run,
        name=spec.name,
        kind=spec.kind,
        inc=inc,
        seed=seed,
        radius=spec.radius,
        speed=spec.speed,
        caution_speed=spec.caution_speed,
        range_factor=spec.range_factor,
        arm_length=spec.arm_length,
        has_vision=spec.vision_range > 0,
        chirp_every=spec.chirp_every,
    )


# ---------------------------------------------------------------- memory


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


# ---------------------------------------------------------------- output


class Output(Struct, frozen=True):
    """What the brain decided for one tick."""

    heading: int | None
    speed: int
    arm: ArmCommand | None
    sense: list[SenseRequest]
    rf: list[RfMsg]
    events: list[Event]
    plan: str
    ops: int
    deferred: int


class Outcome(Struct, frozen=True):
    """The end of one of this creature's own locate requests, handed to its task within the tick."""

    key: int
    found: bool
    object: str | None = None
    x: int = 0
    y: int = 0
    by: str | None = None
    hops: int = 0
    reason: str = ""


def msg_id(msg: RfMsg) -> MsgId:
    """The id naming one RF message."""
    return MsgId(msg.sender, msg.inc, msg.seq)


M = TypeVar(
    "M", Chirp, LocateRequest, LocateReply, HelpRequest, HelpClaim, HelpConfirm, HelpProgress, HelpDone, HelpCancel
)

_encoder = msgspec.msgpack.Encoder()


class Ctx:
    """One tick's working state: the memory being rewritten and the output being built."""

    __slots__ = (
        "arm",
        "budget",
        "events",
        "heading",
        "mem",
        "obs",
        "ops",
        "outcomes",
        "p",
        "plan",
        "rf",
        "roster",
        "sense",
        "speed",
    )

    def __init__(self, obs: Observation, roster: Sequence[str], memory: Memory, persona: Persona, budget: int) -> None:
        self.obs = obs
        self.roster = sorted(set(roster) | {persona.name})
        self.mem = memory
        self.p = persona
        self.budget = budget
        self.ops = 0
        self.heading: int | None = None
        self.speed = 0
        self.arm: ArmCommand | None = None
        self.sense: list[SenseRequest] = []
        self.rf: list[RfMsg] = []
        self.events: list[Event] = []
        self.plan = "idle"
        self.outcomes: list[Outcome] = []

    @property
    def me(self) -> str:
        """This creature's name."""
        return self.p.name

    @property
    def now(self) -> int:
        """The tick being decided."""
        return self.obs.tick

    @property
    def xy(self) -> tuple[int, int]:
        """Where odometry says the creature is."""
        return (self.obs.x, self.obs.y)

    def charge(self, ops: int) -> None:
        """Spend ops from the tick's budget."""
        self.ops += ops

    def update(self, **changes: Any) -> None:
        """Replace fields of the memory being written."""
        self.mem = msgspec.structs.replace(self.mem, **changes)

    def set_task(self, **changes: Any) -> None:
        """Replace fields of the current task (no-op without one)."""
        if self.mem.task is not None:
            self.update(task=msgspec.structs.replace(self.mem.task, **changes))

    def send(self, cls: type[M], **fields: Any) -> M:
        """Build one RF message with this creature's envelope and the next seq, and queue it."""
        msg = cls(
            run=self.p.run, sender=self.p.name, inc=self.p.inc, seq=self.mem.next_seq, tick=self.obs.tick, **fields
        )
        self.update(next_seq=self.mem.next_seq + 1)
        self.charge(COST_RF_BASE + len(_encoder.encode(msg)) // 8)
        self.rf.append(msg)
        return msg

    def event(self, kind: str, **fields: Any) -> None:
        """Record one event of this tick."""
        self.events.append(Event(tick=self.obs.tick, kind=kind, creature=self.p.name, **fields))
