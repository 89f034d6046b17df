"""`decide`: one tick of a creature's control loop, dispatched by kind, under a deterministic ops budget."""

from __future__ import annotations

from collections.abc import Sequence

import coop_actors.behaviours.help as help
import coop_actors.behaviours.locate as locate
import coop_actors.behaviours.retrieval as retrieval
from coop_actors.behaviours.context import Ctx, Output, msg_id
from coop_actors.behaviours.memory import Memory
from coop_actors.behaviours.motion import record_obstacle, runaway, sense, wander
from coop_actors.behaviours.persona import Persona
from coop_actors.behaviours.tunables import BEHAVIOUR_RESERVE, COST_MESSAGE, MAX_DEFERRED, MAX_SEEN
from protocol.messages import (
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
    Observation,
    RfMsg,
)

__all__ = ["decide"]


def _dispatch(ctx: Ctx, msg: RfMsg) -> None:
    """Hand one fresh RF message to the side of the protocol it belongs to."""
    if isinstance(msg, LocateRequest):
        locate.on_request(ctx, msg)
    elif isinstance(msg, LocateReply):
        locate.on_reply(ctx, msg)
    elif isinstance(msg, HelpRequest):
        help.on_request(ctx, msg)
    elif isinstance(msg, HelpClaim):
        help.on_claim(ctx, msg)
    elif isinstance(msg, HelpConfirm):
        help.on_confirm(ctx, msg)
    elif isinstance(msg, HelpProgress):
        help.on_progress(ctx, msg)
    elif isinstance(msg, HelpDone):
        help.on_done(ctx, msg)
    elif isinstance(msg, HelpCancel):
        help.on_cancel(ctx, msg)


def _for_me(ctx: Ctx, msg: RfMsg) -> bool:
    """Whether a message concerns this creature: broadcasts do, addressed ones only when addressed to it."""
    if msg.sender == ctx.me or isinstance(msg, Chirp):
        return False
    to = getattr(msg, "to", None)
    return to is None or to == ctx.me


def _handle_inbox(ctx: Ctx, inbox: Sequence[RfMsg]) -> int:
    """Handle deferred then new messages in order until the budget would run out; returns how many wait."""
    queue = [*ctx.mem.deferred, *inbox]
    reserve = min(BEHAVIOUR_RESERVE, ctx.budget // 4)
    seen = set(ctx.mem.seen)
    fresh = list(ctx.mem.seen)
    rest: list[RfMsg] = []
    for i, msg in enumerate(queue):
        if ctx.ops + COST_MESSAGE + reserve > ctx.budget:
            rest = queue[i:]
            break
        ctx.charge(COST_MESSAGE)
        if not _for_me(ctx, msg):
            continue
        mid = msg_id(msg)
        if mid in seen:
            continue  # a duplicated delivery: the first copy was handled already
        seen.add(mid)
        fresh.append(mid)
        _dispatch(ctx, msg)
    ctx.update(seen=fresh[-MAX_SEEN:], deferred=rest[-MAX_DEFERRED:])
    return len(ctx.mem.deferred)


def _wanderer(ctx: Ctx) -> None:
    """The minimal round creature: wander, stay out of trouble, chirp where it is."""
    ping = sense(ctx)
    if ping is not None:
        record_obstacle(ctx, ping)
        runaway(ctx, ping)
        ctx.plan = "runaway"
    else:
        wander(ctx)
        ctx.plan = "wander"
    every = ctx.p.chirp_every
    if every and (ctx.now - ctx.mem.chirp_tick >= every or ctx.now < ctx.mem.chirp_tick):
        ctx.send(Chirp, x=ctx.obs.x, y=ctx.obs.y)
        ctx.update(chirp_tick=ctx.now)


def _beacon(ctx: Ctx) -> None:
    """A beacon stays put (vision needs a still platform) and serves the locate chain."""
    ctx.heading = None
    ctx.speed = 0
    ctx.plan = "locating" if ctx.sense or ctx.mem.sensing >= 0 else "idle"


def _run(ctx: Ctx, inbox: Sequence[RfMsg]) -> int:
    retrieval.handle_commands(ctx)
    locate.on_vision(ctx)
    deferred = _handle_inbox(ctx, inbox)
    locate.maintain(ctx)
    if ctx.p.kind == "retriever":
        help.maintain(ctx)
        retrieval.step(ctx)
    elif ctx.p.kind == "wanderer":
        _wanderer(ctx)
    else:
        _beacon(ctx)
    return deferred


def decide(
    obs: Observation,
    inbox: Sequence[RfMsg],
    roster: Sequence[str],
    memory: Memory,
    persona: Persona,
    ops_budget: int,
) -> tuple[Output, Memory]:
    """Decide one tick: actions, vision requests, RF messages and events, and the memory to keep."""
    ctx = Ctx(obs, roster, memory, persona, ops_budget)
    try:
        deferred = _run(ctx, inbox)
    except Exception as exc:  # a brain must never take its process down: keep the old memory, do nothing
        fault = Event(tick=obs.tick, kind="brain_error", creature=persona.name, reason=type(exc).__name__)
        return Output(None, 0, None, [], [], [fault], "error", ctx.ops, 0), memory
    out = Output(
        heading=ctx.heading,
        speed=ctx.speed,
        arm=ctx.arm,
        sense=ctx.sense,
        rf=ctx.rf,
        events=ctx.events,
        plan=ctx.plan,
        ops=ctx.ops,
        deferred=deferred,
    )
    return out, ctx.mem
