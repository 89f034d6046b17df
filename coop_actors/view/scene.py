"""The scene the page and the renders draw: one tick of a run as plain JSON values (pure).

A live feed and a replay gather the same inputs (the world frame of a tick, each creature's
latest ring and vision readings, the injector decisions around it, what the events so far say
about help episodes, sleep and deaths) into a `Moment`; `build_scene` turns it into the one
document the browser and `coop trace render` draw, so both draw the same picture.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import msgspec

from coop_actors.trace.foxglove import outline
from protocol.messages import Counters, Event, FaultItem, WorldFrame
from protocol.scenario import Scenario

__all__ = [
    "FADE",
    "Episode",
    "Flight",
    "Located",
    "Member",
    "Moment",
    "Scan",
    "Sensed",
    "Status",
    "build_scene",
    "family_of",
    "flight_of",
    "fold_status",
    "layout_scene",
    "members_of",
    "scans_of",
    "sensed_of",
    "visible_flights",
]

FADE = 12  # ticks a message line, a vision scan or a locate answer stays on the page after it happened
LOCATED_FADE = 3 * FADE  # a locate thread's answer is rarer and worth a longer look
COUNTER_FIELDS = ("rf_sent", "rf_delivered", "rf_dropped", "rf_duplicated")


@dataclass(frozen=True, slots=True)
class Member:
    """What the scenario says of one creature that the picture needs."""

    kind: str = ""
    arm_length: float = 0.0
    range_factor: float = 2.0


def members_of(scenario: Mapping[str, Any]) -> dict[str, Member]:
    """Each creature's kind, arm and ring range from a scenario as plain values (empty: no scenario)."""
    out: dict[str, Member] = {}
    for c in scenario.get("creatures", []) or []:
        if isinstance(c, Mapping) and c.get("name"):
            out[str(c["name"])] = Member(
                str(c.get("kind", "")), float(c.get("arm_length", 0) or 0), float(c.get("range_factor", 2.0) or 2.0)
            )
    return out


@dataclass(frozen=True, slots=True)
class Scan:
    """One vision answer a creature got: what it looked for, and where it was seen (or why not)."""

    tick: int
    creature: str
    request: str
    found: bool
    object: str | None
    x: int
    y: int
    reason: str
    obstructed_by: tuple[str, ...]


@dataclass(frozen=True, slots=True)
class Sensed:
    """One creature's ring readings at a tick: the nearest obstruction, and the one about its tow."""

    tick: int
    ring: tuple[int, int] | None = None  # angle (world degrees), distance from the centre
    tow: tuple[int, int, int, int] | None = None  # angle, distance, away, gap


def sensed_of(o: Any) -> Sensed:
    """The ring readings of an observation (the wire's or a trace's plain mirror: same field names)."""
    p, t = o.proximity, o.tow_proximity
    return Sensed(
        int(o.tick),
        (int(p.angle), int(p.distance)) if p is not None else None,
        (int(t.angle), int(t.distance), int(t.away), int(t.gap)) if t is not None else None,
    )


def scans_of(o: Any, creature: str) -> list[Scan]:
    """The vision answers an observation carries."""
    return [
        Scan(
            int(o.tick),
            creature,
            str(v.request),
            bool(v.found),
            v.object,
            int(v.x),
            int(v.y),
            str(v.reason),
            tuple(v.obstructed_by),
        )
        for v in o.vision
    ]


@dataclass(frozen=True, slots=True)
class Flight:
    """One receiver's injector decision about one message: sent at a tick, due at ticks (none: dropped)."""

    id: str
    kind: str
    sender: str
    receiver: str
    sent: int
    due: tuple[int, ...]
    cause: str

    @property
    def last(self) -> int:
        """The last tick the message is about: its last delivery, or its send when it was dropped."""
        return max(self.due) if self.due else self.sent


def flight_of(receiver: str, item: FaultItem) -> Flight:
    """A wire decision as a Flight."""
    m = item.msg
    return Flight(
        f"{m.sender}.{m.inc}.{m.seq}", item.kind, m.sender, receiver, item.sent_tick, tuple(item.due), item.cause
    )


def visible_flights(flights: Iterable[Flight], tick: int, fade: int = FADE) -> list[Flight]:
    """The decisions worth a line at tick: sent by then, and delivered or dropped no more than fade ticks ago."""
    return [f for f in flights if f.sent <= tick and tick - f.last <= fade]


def family_of(kind: str) -> str:
    """Which protocol a message kind belongs to: the page colours each family."""
    if kind.startswith("locate"):
        return "locate"
    if kind.startswith("help"):
        return "help"
    return "chirp" if kind == "chirp" else "other"


@dataclass(frozen=True, slots=True)
class Episode:
    """An open `:help-with obstacle`: who is stuck where since when, who claimed it and who is helping."""

    requester: str
    since: int
    x: int | None
    y: int | None
    claims: tuple[str, ...] = ()
    helper: str | None = None


@dataclass(frozen=True, slots=True)
class Located:
    """A locate thread's answer: who asked, which beacon saw the object, where, in how many hops."""

    tick: int
    creature: str
    by: str | None
    object: str | None
    x: int | None
    y: int | None
    hops: int | None


@dataclass(frozen=True, slots=True)
class Status:
    """What the events so far say: open help episodes, who sleeps, who is gone, recent locate answers."""

    episodes: Mapping[str, Episode] = field(default_factory=dict)
    asleep: frozenset[str] = frozenset()
    gone: frozenset[str] = frozenset()
    located: tuple[Located, ...] = ()
    paths: Mapping[str, tuple[tuple[int, int], ...]] = field(default_factory=dict)  # navigation = "map": corners


_CLOSES_EPISODE = ("help_received", "help_withdrawn", "help_timeout")


def fold_status(status: Status, events: Iterable[Event]) -> Status:
    """The status after events, in their order (a pure fold: the live feed and the replay share it)."""
    episodes = dict(status.episodes)
    asleep, gone = set(status.asleep), set(status.gone)
    located = list(status.located)
    paths = dict(status.paths)
    for ev in events:
        k, who = ev.kind, ev.creature
        if k == "help_requested":
            episodes[who] = Episode(who, ev.tick, ev.x, ev.y)
        elif k == "help_claimed" and ev.other in episodes:
            ep = episodes[ev.other]
            episodes[ev.other] = replace(ep, claims=(*ep.claims, who), helper=ep.helper or who)
        elif k in _CLOSES_EPISODE:
            episodes.pop(who, None)
        elif k == "help_done":
            for name, ep in list(episodes.items()):
                if ep.helper == who:
                    rest = tuple(c for c in ep.claims if c != who)
                    episodes[name] = replace(ep, claims=rest, helper=rest[0] if rest else None)
        elif k == "slept":
            asleep.add(who)
        elif k == "woke":
            asleep.discard(who)
        elif k in ("died", "killed"):
            gone.add(who)
            episodes.pop(who, None)
        elif k == "restarted":
            gone.discard(who)
            asleep.discard(who)
        elif k == "located":
            located.append(Located(ev.tick, who, ev.by, ev.object, ev.x, ev.y, ev.hops))
        if k == "path_planned" and ev.path:
            paths[who] = tuple((int(x), int(y)) for x, y in ev.path)
        elif k in _ENDS_PATH:
            paths.pop(who, None)
    last = max((loc.tick for loc in located), default=0)
    located = [loc for loc in located if last - loc.tick <= LOCATED_FADE]
    return Status(episodes, frozenset(asleep), frozenset(gone), tuple(located), paths)


# A planned path is drawn until another replaces it, or its errand ends, or no way is found.
_ENDS_PATH = ("path_planned", "task_done", "help_done", "task_yielded", "died", "killed", "restarted")


@dataclass(frozen=True, slots=True)
class Moment:
    """Everything one tick's picture is made of."""

    frame: WorldFrame
    sensed: Mapping[str, Sensed] = field(default_factory=dict)
    scans: Sequence[Scan] = ()
    flights: Sequence[Flight] = ()
    status: Status = Status()
    plans: Mapping[str, str] = field(default_factory=dict)
    counters: Mapping[str, Counters] = field(default_factory=dict)
    trails: Mapping[str, Sequence[tuple[int, int]]] = field(default_factory=dict)
    tally: Mapping[str, int] = field(default_factory=dict)
    addressees: Mapping[str, str | None] = field(default_factory=dict)  # message id -> whom it is for (None: all)


def _body(b: Any, m: Moment, member: Member) -> dict[str, Any]:
    s = m.sensed.get(b.name)
    ring = tow = None
    if s is not None and s.ring is not None:
        ring = {"angle": s.ring[0], "distance": s.ring[1]}
    if s is not None and s.tow is not None:
        tow = {"angle": s.tow[0], "distance": s.tow[1], "away": s.tow[2], "gap": s.tow[3]}
    c = m.counters.get(b.name)
    arm = member.arm_length or 2.0 * b.radius
    return {
        "name": b.name,
        "kind": member.kind,
        "x": b.x,
        "y": b.y,
        "heading": b.heading,
        "radius": b.radius,
        "arm": b.arm_extended,
        "arm_dir": b.arm_direction,
        "reach": b.radius + arm,
        "holding": b.holding,
        "alive": b.alive and b.name not in m.status.gone,
        "asleep": b.name in m.status.asleep,
        "plan": m.frame.plans.get(b.name) or m.plans.get(b.name, ""),  # the frame's own, else the last known
        "ring_range": member.range_factor * b.radius,
        "ring": ring,
        "tow": tow,
        "counters": {f: getattr(c, f) for f in COUNTER_FIELDS} if c is not None else {},
    }


def _object(o: Any) -> dict[str, Any]:
    pts = (
        []
        if o.shape == "cylinder"
        else [[round(x, 1), round(y, 1)] for x, y in outline(o.shape, o.size, o.x, o.y, o.heading)]
    )
    return {
        "name": o.name,
        "shape": o.shape,
        "size": o.size,
        "x": o.x,
        "y": o.y,
        "heading": o.heading,
        "held_by": o.held_by,
        "outline": pts,
    }


def _flight(f: Flight, tick: int, addressees: Mapping[str, str | None]) -> dict[str, Any]:
    to = addressees.get(f.id)
    return {
        "id": f.id,
        "kind": f.kind,
        "family": family_of(f.kind),
        "from": f.sender,
        "to": f.receiver,
        "sent": f.sent,
        "due": list(f.due),
        "cause": f.cause,
        "dropped": not f.due,
        "overheard": to is not None and to != f.receiver,  # the radio is a broadcast: others hear it too
        "age": tick - f.last,
    }


def _fault_row(f: Flight) -> dict[str, Any]:
    when = f"due {list(f.due)}" if f.due else "dropped"
    return {
        "tick": f.sent,
        "cause": f.cause,
        "text": f"t={f.sent} {f.sender} -> {f.receiver} {f.kind} {f.id} {f.cause} ({when})",
    }


def build_scene(m: Moment, members: Mapping[str, Member], fade: int = FADE) -> dict[str, Any]:
    """The JSON document of one tick's picture (see the module docstring)."""
    f, t = m.frame, m.frame.tick
    flights = sorted(visible_flights(m.flights, t, fade), key=lambda x: (x.sent, x.id, x.receiver))
    return {
        "tick": t,
        "radius": f.radius,
        "bodies": [_body(b, m, members.get(b.name, Member())) for b in f.bodies],
        "objects": [_object(o) for o in f.objects],
        "trails": {name: [list(p) for p in pts] for name, pts in m.trails.items()},
        "messages": [_flight(x, t, m.addressees) for x in flights],
        "scans": [
            {**asdict(s), "obstructed_by": list(s.obstructed_by), "age": t - s.tick}
            for s in m.scans
            if 0 <= t - s.tick <= fade
        ],
        "help": [
            {
                "requester": e.requester,
                "helper": e.helper,
                "claims": list(e.claims),
                "x": e.x,
                "y": e.y,
                "since": e.since,
            }
            for e in m.status.episodes.values()
        ],
        "located": [
            {
                "creature": x.creature,
                "by": x.by,
                "object": x.object,
                "x": x.x,
                "y": x.y,
                "hops": x.hops,
                "age": t - x.tick,
            }
            for x in m.status.located
            if 0 <= t - x.tick <= LOCATED_FADE
        ],
        "paths": [{"creature": name, "points": [list(p) for p in pts]} for name, pts in sorted(m.status.paths.items())],
        "faults": [_fault_row(x) for x in flights if x.cause != "deliver"][-20:],
        "tally": dict(sorted(m.tally.items())),
    }


def layout_scene(run: str, scenario: Scenario, members: Mapping[str, Member] | None = None) -> dict[str, Any]:
    """The picture of a scenario before its first tick: the work area, and every body where it starts.

    A page draws it until the run's first scene arrives, so it is never blank (`tick` is None).
    """
    from world_service.frames import frame_of  # the world's own tick 0, imported only when a page asks
    from world_service.state import initial_state

    frame = frame_of(run, initial_state(scenario), [], {})
    doc = build_scene(Moment(frame), members if members is not None else members_of(msgspec.to_builtins(scenario)))
    doc["tick"] = None
    return doc
