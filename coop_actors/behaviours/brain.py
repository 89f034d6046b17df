"""`decide`: one tick of a creature's control loop, dispatched by kind, under a deterministic ops budget.

A tick runs in stages, each checked against the ops budget before it starts (ops are charged as the
work is done: messages decoded and handled, ring readings, plan steps, messages composed):

1. Operator commands and last tick's vision answers. Never skipped: each comes once, in one
   observation, and skipping it would lose it (there is at most one vision answer a tick).
2. The inbox: the messages left waiting first, then the new ones, in order, while the budget keeps a
   reserve for the stages after it, and at most ``inbox_limit`` of them (Budget.inbox). The rest wait
   in ``Memory.deferred`` for the next tick, in order: a burst is delayed, not lost, and every
   protocol here already lives with delay. Only past MAX_DEFERRED are the oldest dropped (counted).
3. Protocol upkeep (hop timeouts, help heartbeats and timeouts): a check it cannot afford waits for
   the next tick, so a timer fires a tick late; the timers compare ticks, so nothing else changes.
4. Sensing and survival: the ring is always read, and :feel-force / :runaway always run on a ping. A
   creature that cannot afford to think must still not drive into what it senses.
5. The plan (Table 2, a wander): checked before each precondition. A step it cannot afford degrades
   the tick instead: survival if something is in range, else the last heading at no more than caution
   speed and no faster than the creature moved last tick (so a beacon or a waiting retriever stays
   still). The task's memory is not touched, so the next affordable tick resumes where this one stopped.
6. Sending is the loop's: it encodes each frame, charging its bytes, while ops are left; the rest wait
   in its outbox. The first frame of a tick always goes, so the outbox drains.

Ops spent can pass the budget only by what is never skipped (stage 1, survival, a tick's first frame)
and by the handler or plan step already under way when the budget ran out, which finishes: half a
step would leave the protocols' memory inconsistent.
"""

from __future__ import annotations

from collections.abc import Sequence

import coop_actors.behaviours.handover as handover
import coop_actors.behaviours.help as help
import coop_actors.behaviours.locate as locate
import coop_actors.behaviours.retrieval as retrieval
import coop_actors.behaviours.spacemap as spacemap
from coop_actors.behaviours.context import Ctx, Output, msg_id
from coop_actors.behaviours.memory import Memory
from coop_actors.behaviours.motion import hold_course, record_obstacle, runaway, sense, wander
from coop_actors.behaviours.persona import Persona
from coop_actors.behaviours.tunables import COST_MESSAGE, COST_PRECONDITION, MAX_DEFERRED, MAX_SEEN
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
    TaskNote,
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
    elif isinstance(msg, TaskNote) and ctx.p.kind == "retriever" and handover.on_note(ctx, msg):
        # Another carries this task and keeps it (the owner, or a lower name), or did it: let go of it, silently.
        task = ctx.mem.task
        reason = "done" if msg.done else f"{task.kind}@{handover.carried(ctx, task)[1]}" if task is not None else None
        help.end_task(ctx, "task_yielded", announce=False, other=msg.sender, by=msg.owner, reason=reason)


def _for_me(ctx: Ctx, msg: RfMsg) -> bool:
    """Whether a message concerns this creature: broadcasts do, addressed ones only when addressed to it."""
    if msg.sender == ctx.me or isinstance(msg, Chirp):
        return False
    to = getattr(msg, "to", None)
    return to is None or to == ctx.me


def _handle_inbox(ctx: Ctx, inbox: Sequence[RfMsg]) -> int:
    """Handle deferred then new messages in order while the budgets allow; returns how many wait."""
    queue = [*ctx.mem.deferred, *inbox]
    limit = len(queue) if ctx.inbox_limit is None else ctx.inbox_limit
    keep = ctx.behaviour_reserve
    seen = set(ctx.mem.seen)
    fresh = list(ctx.mem.seen)
    rest: list[RfMsg] = []
    mapped = ctx.p.navigation == "map" and ctx.p.kind == "retriever"
    for i, msg in enumerate(queue):
        if i >= limit or not ctx.affords(COST_MESSAGE, keep):
            rest = queue[i:]
            break
        ctx.charge(COST_MESSAGE)
        mine = _for_me(ctx, msg)
        # A space map also learns from the locate answers it overhears, sent to others.
        if not mine and not (mapped and isinstance(msg, LocateReply) and msg.sender != ctx.me):
            continue
        mid = msg_id(msg)
        if mid in seen:
            continue  # a duplicated delivery: the first copy was handled already
        seen.add(mid)
        fresh.append(mid)
        if mapped:
            spacemap.feed_message(ctx, msg)
        if mine:
            _dispatch(ctx, msg)
    waiting = rest[-MAX_DEFERRED:]
    ctx.dropped += len(rest) - len(waiting)
    ctx.update(seen=fresh[-MAX_SEEN:], deferred=waiting)
    return len(waiting)


def _wanderer(ctx: Ctx) -> None:
    """The minimal round creature: wander, stay out of trouble, chirp where it is."""
    ping = sense(ctx)
    if ping is not None:
        record_obstacle(ctx, ping)
        runaway(ctx, ping)  # survival: never skipped
        ctx.plan = "runaway"
    elif ctx.affords(COST_PRECONDITION, ctx.send_reserve):
        ctx.charge(COST_PRECONDITION)
        wander(ctx)
        ctx.plan = "wander"
    else:
        hold_course(ctx, None)
        return  # a degraded tick does not chirp either: the chirp goes on the next affordable tick
    every = ctx.p.chirp_every
    if every and (ctx.now - ctx.mem.chirp_tick >= every or ctx.now < ctx.mem.chirp_tick):
        ctx.send(Chirp, x=ctx.obs.x, y=ctx.obs.y)
        ctx.update(chirp_tick=ctx.now)


def _beacon(ctx: Ctx) -> None:
    """A beacon serves the locate chain standing still (vision needs a still platform), out of harm's way.

    Anything its ring senses, it moves away from at caution speed until out of range: the paper's "a
    safe distance". Vision asked for while it moves is refused ("moving") and the chain handles that.
    """
    ping = sense(ctx)
    if ping is not None:
        runaway(ctx, ping)  # survival: never skipped
        ctx.plan = "runaway"
        return
    ctx.heading = None
    ctx.speed = 0
    ctx.plan = "locating" if ctx.sense or ctx.mem.sensing >= 0 else "idle"


def _run(ctx: Ctx, inbox: Sequence[RfMsg]) -> int:
    retrieval.handle_commands(ctx)  # stage 1 (never skipped)
    locate.on_vision(ctx)
    deferred = _handle_inbox(ctx, inbox)  # stage 2
    locate.maintain(ctx)  # stage 3, checked relay by relay
    if ctx.p.kind == "retriever":
        help.maintain(ctx)
        handover.maintain(ctx)
        retrieval.step(ctx)  # stages 4 and 5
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
    inbox_limit: int | None = None,
    unsent: frozenset[int] = frozenset(),
) -> tuple[Output, Memory]:
    """Decide one tick: actions, vision requests, RF messages and events, and the memory to keep.

    ops_budget bounds the tick's ops and inbox_limit the messages it handles (None: no limit);
    unsent names the seqs of its own messages the radio has not sent yet (timers wait for them).
    """
    ctx = Ctx(obs, roster, memory, persona, ops_budget, inbox_limit, unsent)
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
        dropped=ctx.dropped,
        degraded=ctx.degraded,
        upkeep_waited=ctx.upkeep_waited,
        cut=ctx.cut,
    )
    return out, ctx.mem
