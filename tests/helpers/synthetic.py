"""A synthetic run: plausible, deterministic bus traffic of a co-op made without any process (tests, benchmarks)."""

# Fault decisions come from the real injector (protocol.faults.decide) and each creature counts its drops the way
# the creature loop does, so the counters in its acts agree with the decisions in the trace.

from __future__ import annotations

import heapq
import math
import random
import zlib
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any, cast

import msgspec

from protocol.codec import encode
from protocol.faults import FaultPlan, decide
from protocol.keys import Keys
from protocol.messages import (
    Act,
    BodyPose,
    Bye,
    Chirp,
    Counters,
    Event,
    FaultDecisions,
    FaultItem,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpRequest,
    LocateReply,
    LocateRequest,
    Msg,
    MsgId,
    ObjectPose,
    Observation,
    RfMsg,
    RunEnd,
    SentCount,
    Tick,
    WorldFrame,
)
from protocol.scenario import CHIRP_EVERY, CreatureSpec, ObjectSpec, Scenario

__all__ = ["SynthOptions", "key_of", "synthetic_messages", "synthetic_scenario", "synthetic_traffic"]

SHAPES = ("cylinder", "block", "triangle")


@dataclass(frozen=True, slots=True)
class SynthOptions:
    """Shape of a synthetic run."""

    run_id: str = "synth-1-000000"
    seed: int = 1
    ticks: int = 100
    wanderers: int = 2
    retrievers: int = 3
    beacons: int = 2
    objects: int = 6
    radius: int = 400
    faults: FaultPlan = field(default_factory=FaultPlan)
    chirp_every: int = CHIRP_EVERY
    locate_every: int = 40
    help_every: int = 150
    observations: bool = True


def _names(o: SynthOptions) -> list[tuple[str, str]]:
    return (
        [(f"w{i + 1}", "wanderer") for i in range(o.wanderers)]
        + [(f"r{i + 1}", "retriever") for i in range(o.retrievers)]
        + [(f"b{i + 1}", "beacon") for i in range(o.beacons)]
    )


def synthetic_scenario(o: SynthOptions) -> Scenario:
    """The scenario a synthetic run pretends to have been started with."""
    rng = random.Random(o.seed)
    creatures = []
    for i, (name, kind) in enumerate(_names(o)):
        a = 2 * math.pi * i / max(1, len(_names(o)))
        creatures.append(
            CreatureSpec(
                name=name,
                kind=cast(Any, kind),
                x=round(0.6 * o.radius * math.cos(a)),
                y=round(0.6 * o.radius * math.sin(a)),
                radius=8 if kind == "beacon" else 12,
                arm_length=0 if kind == "beacon" else 30,
                vision_range=700 if kind == "beacon" else 0,
            )
        )
    objects = [
        ObjectSpec(
            name=f"{SHAPES[i % 3].capitalize()}{i + 1}",
            shape=cast(Any, SHAPES[i % 3]),
            size=15,
            x=rng.randint(-o.radius // 2, o.radius // 2),
            y=rng.randint(-o.radius // 2, o.radius // 2),
        )
        for i in range(o.objects)
    ]
    return Scenario(
        name="synthetic", radius=o.radius, objects=objects, creatures=creatures, faults=o.faults, max_ticks=o.ticks
    )


def key_of(keys: Keys, target: str, msg: Msg) -> str:
    """The bus key a message of the run is published on (target: the creature an observation is for)."""
    if isinstance(msg, Tick | RunEnd):
        return keys.tick
    if isinstance(msg, Observation):
        return keys.obs(target)
    if isinstance(msg, Act | Bye):
        return keys.act(msg.sender)
    if isinstance(msg, FaultDecisions):
        return keys.trace_faults(msg.receiver)
    if isinstance(msg, WorldFrame):
        return keys.trace_world
    return keys.rf(msg.sender, str(type(msg).__struct_config__.tag))


@dataclass(slots=True)
class _Body:
    name: str
    kind: str
    x: float
    y: float
    heading: float
    radius: int
    seq: int = 0
    plan: str = "idle"
    episode: int = 0
    counts: dict[str, int] = field(default_factory=dict)
    due: list[tuple[int, int, RfMsg]] = field(default_factory=list)
    helping: str | None = None


def synthetic_messages(o: SynthOptions) -> Iterator[Msg]:
    """Every message of a synthetic run, in the order the bus would carry them."""
    for _target, msg in synthetic_traffic(o):
        yield msg


def synthetic_traffic(o: SynthOptions) -> Iterator[tuple[str, Msg]]:
    """(creature the key names, message) for every message of a synthetic run, in bus order."""
    sc = synthetic_scenario(o)
    rng = random.Random(o.seed * 7919 + 1)
    env: dict[str, Any] = {"run": o.run_id, "inc": 0}
    bodies = {c.name: _Body(c.name, c.kind, c.x, c.y, c.heading, int(c.radius)) for c in sc.creatures}
    names = sorted(bodies)
    beacons = [n for n in names if bodies[n].kind == "beacon"]
    objects = [ObjectPose(s.name, s.shape, int(s.size), int(s.x), int(s.y), 0, None) for s in sc.objects]
    in_flight: list[RfMsg] = []
    order = 0
    for t in range(1, o.ticks + 1):
        sent = [SentCount(n, 1, bodies[n].seq) for n in names if bodies[n].seq]
        if o.observations:
            # Like the world service: each creature's observation on its own key, then the tick all hear.
            for n in names:
                b = bodies[n]
                yield (
                    n,
                    Observation(
                        **env,
                        sender="world",
                        seq=t,
                        tick=t,
                        x=round(b.x),
                        y=round(b.y),
                        heading=round(b.heading) % 360,
                        speed=5,
                        to=n,
                    ),
                )
        yield "world", Tick(**env, sender="world", seq=t, tick=t, sent=sent, roster=names)
        world_events: list[Event] = []
        fresh: list[RfMsg] = []
        for i, n in enumerate(names):
            b = bodies[n]
            items: list[FaultItem] = []
            for m in in_flight:
                if m.sender == n:
                    continue
                kind = str(type(m).__struct_config__.tag)
                d = decide(o.faults, o.seed, kind, m.sender, m.inc, m.seq, n, m.tick)
                items.append(FaultItem(MsgId(m.sender, m.inc, m.seq), kind, m.tick, list(d.due), d.cause))
                if d.dropped:
                    b.counts["rf_dropped"] = b.counts.get("rf_dropped", 0) + 1
                    continue
                if len(d.due) > 1:
                    b.counts["rf_duplicated"] = b.counts.get("rf_duplicated", 0) + 1
                for due in d.due:
                    order += 1
                    heapq.heappush(b.due, (due, order, m))
            inbox: list[RfMsg] = []
            while b.due and b.due[0][0] <= t:
                inbox.append(heapq.heappop(b.due)[2])
            b.counts["rf_delivered"] = b.counts.get("rf_delivered", 0) + len(inbox)
            out, events = _brain(o, t, i, b, inbox, beacons, objects, rng)
            for m in out:
                m = _stamp(m, b, t)
                b.counts["rf_sent"] = b.counts.get("rf_sent", 0) + 1
                b.counts["rf_bytes"] = b.counts.get("rf_bytes", 0) + len(encode(m))
                fresh.append(m)
                yield n, m
            _move(b, rng, o.radius)
            delivered = [MsgId(m.sender, m.inc, m.seq) for m in inbox]
            yield (
                n,
                Act(
                    **{**env, "inc": 1},
                    sender=n,
                    seq=t,
                    tick=t,
                    heading=round(b.heading) % 360,
                    speed=5,
                    rf_count=b.seq,
                    delivered=delivered,
                    events=events,
                    counters=Counters(**b.counts),
                    ops=rng.randint(50, 900),
                    state_bytes=rng.randint(400, 4000),
                    plan=b.plan,
                ),
            )
            world_events.extend(events)
            if items:
                yield n, FaultDecisions(**{**env, "inc": 1}, sender=n, seq=t, tick=t, receiver=n, items=items)
        in_flight = fresh
        if t % 97 == 0:
            a, c = names[t % len(names)], names[(t // 97) % len(names)]
            if a != c:
                world_events.append(Event(tick=t, kind="encounter", creature=a, other=c))
        poses = [
            BodyPose(
                n,
                round(bodies[n].x),
                round(bodies[n].y),
                round(bodies[n].heading) % 360,
                bodies[n].radius,
                bodies[n].plan == "help",
                round(bodies[n].heading) % 360,
                None,
                True,
            )
            for n in names
        ]
        yield (
            "world",
            WorldFrame(
                **env,
                sender="world",
                seq=t,
                tick=t,
                radius=o.radius,
                bodies=poses,
                objects=objects,
                events=world_events,
                digest=f"{t:032x}",
                plans={n: bodies[n].plan for n in names},
            ),
        )
    yield "world", RunEnd(**env, sender="world", seq=o.ticks, tick=o.ticks, outcome="done")
    for n in names:
        # Like a creature process: the final tick's messages are still heard and counted before the bye.
        for m in in_flight:
            if (
                m.sender != n
                and not decide(
                    o.faults, o.seed, str(type(m).__struct_config__.tag), m.sender, m.inc, m.seq, n, m.tick
                ).due
            ):
                bodies[n].counts["rf_dropped"] = bodies[n].counts.get("rf_dropped", 0) + 1
        yield n, Bye(**{**env, "inc": 1}, sender=n, seq=0, tick=o.ticks, counters=Counters(**bodies[n].counts))


def _stamp(m: RfMsg, b: _Body, t: int) -> RfMsg:
    out = msgspec.structs.replace(m, seq=b.seq, tick=t)
    b.seq += 1
    return out


def _move(b: _Body, rng: random.Random, radius: int) -> None:
    b.heading = (b.heading + rng.uniform(-15, 15)) % 360
    nx, ny = b.x + 3 * math.cos(math.radians(b.heading)), b.y + 3 * math.sin(math.radians(b.heading))
    if math.hypot(nx, ny) + b.radius < radius:
        b.x, b.y = nx, ny
    else:
        b.heading = (b.heading + 180) % 360


def _brain(
    o: SynthOptions,
    t: int,
    i: int,
    b: _Body,
    inbox: list[RfMsg],
    beacons: list[str],
    objects: list[ObjectPose],
    rng: random.Random,
) -> tuple[list[RfMsg], list[Event]]:
    """What a creature sends and notes this tick: chirps, locate hops and answers, help episodes."""
    e: dict[str, Any] = {"run": o.run_id, "sender": b.name, "inc": 1, "seq": 0, "tick": t}
    out: list[RfMsg] = []
    events: list[Event] = []
    for m in inbox:
        mid = MsgId(m.sender, m.inc, m.seq)
        if isinstance(m, LocateRequest) and m.to == b.name:
            obj = objects[zlib.crc32(m.object.encode()) % len(objects)] if m.object else objects[0]
            out.append(
                LocateReply(
                    **e,
                    to=m.sender,
                    cause=mid,
                    found=True,
                    object=obj.name,
                    x=obj.x,
                    y=obj.y,
                    by=b.name,
                    hops=1,
                )
            )
        elif isinstance(m, LocateReply) and m.to == b.name:
            events.append(Event(tick=t, kind="located", creature=b.name, object=m.object, by=m.by, x=m.x, y=m.y))
            b.plan = f"goto {m.object}"
        elif isinstance(m, HelpRequest) and b.kind == "retriever" and b.helping is None and b.plan != "stuck":
            out.append(HelpClaim(**e, to=m.sender, episode=m.episode, cause=mid))
            b.helping = m.sender
        elif isinstance(m, HelpClaim) and m.to == b.name and b.plan == "stuck":
            out.append(HelpConfirm(**e, helper=m.sender, episode=m.episode, cause=mid))
            events.append(Event(tick=t, kind="help_confirmed", creature=b.name, helper=m.sender))
            b.plan = "wait for help"
        elif isinstance(m, HelpConfirm) and m.helper == b.name:
            b.plan = "help"
            out.append(HelpDone(**e, to=m.sender, episode=m.episode, cause=mid))
            events.append(Event(tick=t, kind="help_done", creature=b.name, other=m.sender))
            b.helping = None
        elif isinstance(m, HelpDone) and m.to == b.name:
            events.append(Event(tick=t, kind="unstuck", creature=b.name, helper=m.sender))
            b.plan = "retrieve"
    if b.kind == "wanderer" and (t + i) % o.chirp_every == 0:
        out.append(Chirp(**e, x=round(b.x), y=round(b.y)))
    if b.kind == "retriever" and beacons and (t + 7 * i) % o.locate_every == 0:
        target = objects[rng.randrange(len(objects))].name if objects else None
        out.append(LocateRequest(**e, to=beacons[rng.randrange(len(beacons))], origin=b.name, object=target))
        b.plan = f"locate {target}"
    if b.kind == "retriever" and (t + 13 * i) % o.help_every == 0 and b.plan != "stuck":
        b.episode += 1
        b.plan = "stuck"
        events.append(Event(tick=t, kind="stuck", creature=b.name, x=round(b.x), y=round(b.y)))
        events.append(Event(tick=t, kind="help_requested", creature=b.name, x=round(b.x), y=round(b.y)))
        out.append(HelpRequest(**e, episode=b.episode, x=round(b.x), y=round(b.y)))
    return out, events
