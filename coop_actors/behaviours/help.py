"""`:help-with obstacle`, both sides: one confirmed helper per episode, heartbeats, timeouts and repairs."""

from __future__ import annotations

from typing import Any

import msgspec

import coop_actors.behaviours.handover as handover
import coop_actors.behaviours.locate as locate
import coop_actors.behaviours.motion as motion
from coop_actors.behaviours.context import Ctx, msg_id
from coop_actors.behaviours.memory import Claim, Rescue, Task
from coop_actors.behaviours.tunables import (
    CLAIM_RESEND_EVERY,
    CLAIM_RESENDS,
    CLAIM_WAIT,
    COST_PRECONDITION,
    HELP_PATIENCE,
    MAX_EPISODES,
    PROGRESS_EVERY,
    PROGRESS_TIMEOUT,
    REQUEST_RESENDS,
)
from protocol.messages import (
    ArmCommand,
    EventKind,
    HelpCancel,
    HelpClaim,
    HelpConfirm,
    HelpDone,
    HelpProgress,
    HelpRequest,
)

__all__ = [
    "end_task",
    "is_free",
    "maintain",
    "on_cancel",
    "on_claim",
    "on_confirm",
    "on_done",
    "on_progress",
    "on_request",
    "request_help",
    "send_done",
    "task_fields",
    "withdraw",
]


def is_free(ctx: Ctx) -> bool:
    """A retriever that may take a help request: no task, no pending claim, awake."""
    return ctx.p.kind == "retriever" and ctx.mem.task is None and ctx.mem.claim is None and not ctx.mem.asleep


def task_fields(task: Task) -> dict[str, Any]:
    """The Event fields naming a task: its object, or a move's destination."""
    if task.kind == "move" and task.goal is not None:
        return {"x": task.goal[0], "y": task.goal[1]}
    if task.kind == "help":
        return {"object": task.object, "other": task.helping}
    return {"object": task.object}


def end_task(ctx: Ctx, kind: EventKind | None, notify: bool = True, announce: bool = True, **fields: Any) -> None:
    """Clear all retrieval data: withdraw help, forget locates, open the arm, emit the closing event.

    An operator task's end is announced to the peers watching it (handover), unless it was yielded to
    another carrier, which keeps announcing it.
    """
    task = ctx.mem.task
    if task is None:
        return
    if announce:
        handover.ended(ctx, task)
    if ctx.mem.rescue is not None:
        withdraw(ctx)
    if task.locate_key >= 0:
        locate.cancel_own(ctx, task.locate_key)
    if task.kind == "help" and notify and not task.done_sent:
        send_done(ctx, success=False)
    if ctx.obs.holding is not None or ctx.obs.arm_extended:
        ctx.arm = ArmCommand(extend=False, release=True)
    if kind == "task_done" and task.owner is not None:
        fields = {**fields, "by": task.owner, "reason": f"{task.kind}@{task.given}"}  # carried on for its owner
    if kind is not None:
        ctx.event(kind, **{**task_fields(task), **fields})
    ctx.update(task=None, marks=[], marks_target=None, help_requests=0)


# ---------------------------------------------------------------- the stuck creature


def _spare(ctx: Ctx) -> str | None:
    """The object a helper must never take for the obstacle: what the requester tows, or else what it goes for.

    Blocked next to its target, a requester's nearest object is often the target itself; a helper
    that pulled it away would leave the requester chasing it (measured: most fair-fault failures).
    """
    task = ctx.mem.task
    return ctx.obs.holding or (task.object if task is not None and task.kind == "retrieve" else None)


def request_help(ctx: Ctx, x: int, y: int, dist: float) -> None:
    """:set-blocking-obstacles :after — broadcast :help-with the obstacle near (x, y)."""
    if ctx.mem.help_requests >= MAX_EPISODES or ctx.mem.help_failed:
        # The paper's plan never gives up. A helper that could not clear the way, or five helps that did
        # not free it, say the way itself is jammed: step aside first, and ask again when stuck again.
        motion.start_detour(ctx, x, y)
        ctx.update(help_requests=0, help_failed=False)
        return
    episode = ctx.mem.episodes % 65535 + 1
    msg = ctx.send(HelpRequest, episode=episode, x=x, y=y, tow=_spare(ctx))
    rescue = Rescue(episode=episode, x=x, y=y, request_id=msg_id(msg), request_tick=ctx.now, dist=dist)
    ctx.update(episodes=episode, help_requests=ctx.mem.help_requests + 1, rescue=rescue)
    ctx.event("help_requested", x=x, y=y)


def withdraw(ctx: Ctx) -> None:
    """Withdraw the current help episode (the creature got free, or its task ended)."""
    r = ctx.mem.rescue
    if r is None:
        return
    ctx.send(HelpCancel, episode=r.episode, helper=r.helper)
    ctx.update(rescue=None)
    ctx.event("help_withdrawn", helper=r.helper)  # the wait ends here: liveness checkers look for it


def on_claim(ctx: Ctx, msg: HelpClaim) -> None:
    """Confirm the first claimer of the episode; answer every later claim with the same confirm."""
    ctx.charge(COST_PRECONDITION)
    r = ctx.mem.rescue
    if r is None or msg.episode != r.episode:
        return
    if r.helper is None:
        ctx.send(HelpConfirm, helper=msg.sender, episode=r.episode, cause=msg_id(msg))
        ctx.update(
            rescue=msgspec.structs.replace(r, helper=msg.sender, confirm_cause=msg_id(msg), progress_tick=ctx.now)
        )
    elif r.confirm_cause is not None:
        # Repairs a lost confirm for the helper, and tells any other claimer it was not chosen.
        ctx.send(HelpConfirm, helper=r.helper, episode=r.episode, cause=r.confirm_cause)


def on_progress(ctx: Ctx, msg: HelpProgress) -> None:
    """Note the confirmed helper's heartbeat."""
    ctx.charge(COST_PRECONDITION)
    r = ctx.mem.rescue
    if r is not None and msg.episode == r.episode and msg.sender == r.helper:
        ctx.update(rescue=msgspec.structs.replace(r, progress_tick=ctx.now))


def on_done(ctx: Ctx, msg: HelpDone) -> None:
    """The helper removed the obstacle (or could not): clear blocking-obstacles and help-is-on-the-way."""
    ctx.charge(COST_PRECONDITION)
    r = ctx.mem.rescue
    if r is None or msg.episode != r.episode or msg.sender != r.helper:
        return
    # A fresh distance-and-time history, so the creature is not judged stuck by the wait itself.
    ctx.update(rescue=None, marks=[], marks_target=None, last_move_to=-1000, help_failed=not msg.success)
    ctx.event("help_received", helper=msg.sender, reason=None if msg.success else "helper_failed")


# ---------------------------------------------------------------- the helper


def on_request(ctx: Ctx, msg: HelpRequest) -> None:
    """A free retriever claims a help request and waits to be confirmed."""
    ctx.charge(COST_PRECONDITION)
    if not is_free(ctx):
        return
    claim = Claim(
        requester=msg.sender,
        requester_inc=msg.inc,
        episode=msg.episode,
        request_id=msg_id(msg),
        x=msg.x,
        y=msg.y,
        heard=ctx.xy,
        tick=ctx.now,
        tow=msg.tow,
    )
    ctx.send(HelpClaim, to=msg.sender, episode=msg.episode, cause=msg_id(msg))
    ctx.update(claim=claim)


def on_confirm(ctx: Ctx, msg: HelpConfirm) -> None:
    """Start helping if confirmed; give up the claim if someone else was."""
    ctx.charge(COST_PRECONDITION)
    c = ctx.mem.claim
    if c is None or c.requester != msg.sender or c.requester_inc != msg.inc or c.episode != msg.episode:
        return
    ctx.update(claim=None)
    if msg.helper != ctx.me:
        return
    task = Task(
        kind="help",
        started=ctx.now,
        old=c.heard,
        helping=c.requester,
        help_inc=c.requester_inc,
        help_episode=c.episode,
        help_cause=c.request_id,
        progress_tick=ctx.now,
        help_at=(c.x, c.y),
        spare=c.tow,
    )
    ctx.update(task=task, marks=[], marks_target=None, help_requests=0)
    ctx.event("help_claimed", other=c.requester, x=c.x, y=c.y)
    # :locate-object-at the obstacle's coordinates, to learn its name and where it really is.
    ctx.set_task(locate_key=locate.start_own(ctx, at=(c.x, c.y), exclude=c.tow))


def on_cancel(ctx: Ctx, msg: HelpCancel) -> None:
    """The requester withdrew an episode: drop the claim or the help."""
    ctx.charge(COST_PRECONDITION)
    c = ctx.mem.claim
    if c is not None and c.requester == msg.sender and c.episode == msg.episode:
        ctx.update(claim=None)
    task = ctx.mem.task
    if task is not None and task.kind == "help" and task.helping == msg.sender and task.help_episode == msg.episode:
        end_task(ctx, "help_done", notify=False, reason="cancelled")


def send_done(ctx: Ctx, success: bool) -> None:
    """Tell the helped creature the obstacle is out of its way (or that this helper failed)."""
    task = ctx.mem.task
    if task is None or task.helping is None:
        return
    ctx.send(
        HelpDone,
        to=task.helping,
        episode=task.help_episode,
        success=success,
        object=task.object,
        cause=task.help_cause,
    )
    ctx.set_task(done_sent=success, progress_tick=ctx.now)


def _phase(task: Task) -> str:
    if task.object is None:
        return "identifying"
    return "towing" if task.grasped else "approaching"


def maintain(ctx: Ctx) -> None:
    """Per-tick help upkeep on both sides: claim re-sends, heartbeats, claim waits and helper timeouts.

    When its check does not fit the ops budget it waits for the next tick: the timers compare ticks,
    so they fire a tick late and nothing else changes.
    """
    if not ctx.affords(COST_PRECONDITION, ctx.send_reserve):
        ctx.upkeep_waited = True
        return
    ctx.charge(COST_PRECONDITION)
    c = ctx.mem.claim
    if c is not None:
        if c.requester not in ctx.roster or ctx.now < c.tick:
            ctx.update(claim=None)
        elif ctx.now - c.tick >= CLAIM_RESEND_EVERY:
            if c.sends <= CLAIM_RESENDS:
                ctx.send(HelpClaim, to=c.requester, episode=c.episode, cause=c.request_id)
                ctx.update(claim=msgspec.structs.replace(c, sends=c.sends + 1, tick=ctx.now))
            else:
                ctx.update(claim=None)
    task = ctx.mem.task
    if task is not None and task.kind == "help" and task.helping is not None:
        if task.helping not in ctx.roster:
            end_task(ctx, "help_done", notify=False, reason="requester_gone")
        elif ctx.now - task.progress_tick >= PROGRESS_EVERY or ctx.now < task.progress_tick:
            if task.done_sent:
                send_done(ctx, success=True)  # a lost HelpDone would leave the requester waiting
            else:
                ctx.send(HelpProgress, to=task.helping, episode=task.help_episode, phase=_phase(task))
                ctx.set_task(progress_tick=ctx.now)
    _maintain_rescue(ctx)


def _maintain_rescue(ctx: Ctx) -> None:
    r = ctx.mem.rescue
    if r is None:
        return
    if ctx.mem.task is None:
        withdraw(ctx)
        return
    if r.helper is None:
        if ctx.now - r.request_tick < CLAIM_WAIT:
            return
        if r.resends < REQUEST_RESENDS:
            ctx.send(HelpRequest, episode=r.episode, x=r.x, y=r.y, tow=_spare(ctx))  # a resend names it too
            ctx.update(rescue=msgspec.structs.replace(r, request_tick=ctx.now, resends=r.resends + 1))
        else:
            # Nobody came: withdraw and step aside, then try the way (and, if stuck again, help) anew.
            withdraw(ctx)
            motion.start_detour(ctx, r.x, r.y)
        return
    patient = ctx.now - r.request_tick <= HELP_PATIENCE
    if r.helper in ctx.roster and ctx.now - r.progress_tick <= PROGRESS_TIMEOUT and patient:
        return
    ctx.event("help_timeout", helper=r.helper, x=r.x, y=r.y)
    withdraw(ctx)
    if patient:
        request_help(ctx, r.x, r.y, r.dist)  # the helper fell silent or left: ask again
    else:
        motion.start_detour(ctx, r.x, r.y)  # a helper that works this long is not clearing this way
