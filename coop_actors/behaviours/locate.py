"""The paper's single locate request thread: own vision, else the next unvisited creature; replies return hop by hop."""

from __future__ import annotations

from collections.abc import Sequence

import msgspec

from coop_actors.behaviours.context import Ctx, Outcome, msg_id
from coop_actors.behaviours.memory import Answer, Relay
from coop_actors.behaviours.tunables import (
    ANSWER_TTL,
    COST_ITEM,
    COST_PRECONDITION,
    COST_VISION,
    HOP_LIMIT,
    HOP_RETRIES,
    HOP_TIMEOUT,
    MAX_ANSWERS,
    MAX_RELAYS,
    MAX_SEERS,
    RELAY_TTL,
    SENSE_TRIES,
)
from protocol.messages import LocateReply, LocateRequest, MsgId, SenseRequest, VisionResult

__all__ = [
    "cancel_own",
    "maintain",
    "next_hop",
    "on_reply",
    "on_request",
    "on_vision",
    "start_own",
]

NOBODY_SAW_IT = "no_beacon_saw_it"
OBSTRUCTED = "obstructed"


def next_hop(roster: list[str], me: str, visited: list[str], seers: Sequence[str] = ()) -> str | None:
    """The next creature to ask: the first unvisited after me in roster order (wrapping around), seers first.

    Seers are the creatures this one has heard answer a locate with their own vision: asking them first
    saves the hops through creatures that have none. Before anything is heard, roster order.
    """
    names = sorted(set(roster) | {me})
    i = names.index(me)
    order = [n for n in names[i + 1 :] + names[:i] if n not in visited]
    for name in order:
        if name in seers:
            return name
    return order[0] if order else None


def _learn_seer(ctx: Ctx, by: str | None) -> None:
    """Remember that `by` has vision: it answered a locate from its own eyes."""
    if by is None or by == ctx.me:
        return
    ctx.charge(COST_ITEM * len(ctx.mem.seers))
    if ctx.mem.seers and ctx.mem.seers[-1] == by:
        return
    ctx.update(seers=[*(s for s in ctx.mem.seers if s != by), by][-MAX_SEERS:])


def _find(ctx: Ctx, key: int) -> Relay | None:
    for r in ctx.mem.relays:
        if r.key == key:
            return r
    return None


def _put(ctx: Ctx, relay: Relay) -> None:
    ctx.update(relays=[relay if r.key == relay.key else r for r in ctx.mem.relays])


def _drop(ctx: Ctx, key: int) -> None:
    ctx.update(relays=[r for r in ctx.mem.relays if r.key != key])
    if ctx.mem.sensing == key:
        ctx.update(sensing=-1)


def _add(ctx: Ctx, relay: Relay) -> Relay:
    ctx.update(relays=[*ctx.mem.relays, relay], next_key=ctx.mem.next_key + 1)
    return relay


def start_own(
    ctx: Ctx, object: str | None = None, at: tuple[int, int] | None = None, exclude: str | None = None
) -> int:
    """Begin locating an object (or identifying the object at a point) for this creature; returns the key."""
    relay = Relay(
        key=ctx.mem.next_key,
        started=ctx.now,
        origin=ctx.me,
        upstream=None,
        upstream_ids=[],
        object=object,
        at=at,
        visited=[ctx.me],
        hops=0,
        state="sense" if ctx.p.has_vision else "waiting",
        exclude=exclude,
    )
    _add(ctx, relay)
    if not ctx.p.has_vision:
        _advance(ctx, relay)
    return relay.key


def cancel_own(ctx: Ctx, key: int) -> None:
    """Forget one of this creature's own locate requests (its task ended)."""
    relay = _find(ctx, key)
    if relay is not None and relay.upstream is None:
        _drop(ctx, key)


def _names(reason: str) -> list[str]:
    if not reason.startswith(OBSTRUCTED + ":"):
        return []
    return [n for n in reason[len(OBSTRUCTED) + 1 :].split(",") if n]


def _failure_reason(relay: Relay, reason: str) -> str:
    names = sorted(set(relay.obstructed) | set(_names(reason)))
    if names:
        return f"{OBSTRUCTED}:{','.join(names)}"
    if relay.blocked or reason.startswith(OBSTRUCTED):
        return OBSTRUCTED
    return reason or NOBODY_SAW_IT


def _finish(
    ctx: Ctx,
    relay: Relay,
    found: bool,
    object: str | None = None,
    x: int = 0,
    y: int = 0,
    by: str | None = None,
    hops: int = 0,
    reason: str = "",
    held: bool = False,
) -> None:
    """End a relay: hand its own outcome to the task, or reply to whoever asked."""
    _drop(ctx, relay.key)
    if not found:
        reason = _failure_reason(relay, reason)
    if relay.upstream is None:
        ctx.outcomes.append(Outcome(relay.key, found, object, x, y, by, hops, reason, held))
        return
    reply = ctx.send(
        LocateReply,
        to=relay.upstream,
        cause=relay.upstream_ids[-1],
        found=found,
        object=object,
        x=x,
        y=y,
        by=by,
        hops=min(hops, 65535),
        reason=reason,
        held=held,
    )
    ctx.charge(COST_ITEM * len(ctx.mem.answers))
    keep = [a for a in ctx.mem.answers if ctx.now - a.tick <= ANSWER_TTL][-(MAX_ANSWERS - 1) :]
    answer = Answer(
        relay.upstream, list(relay.upstream_ids), ctx.now, found, object, x, y, by, reply.hops, reason, held
    )
    ctx.update(answers=[*keep, answer])


def _advance(ctx: Ctx, relay: Relay) -> None:
    """Pass the request on to the next unvisited creature, or end it when there is none."""
    ctx.charge(COST_ITEM * (len(ctx.roster) + len(relay.visited)))
    nxt = next_hop(ctx.roster, ctx.me, relay.visited, ctx.mem.seers)
    if nxt is None:
        _finish(ctx, relay, False, relay.object, reason=NOBODY_SAW_IT)
        return
    if relay.hops + 1 > HOP_LIMIT:
        _finish(ctx, relay, False, relay.object, reason="hop_limit")
        return
    # The trace follows a forward back to what this creature was asked (or, for its own, its first ask).
    cause = relay.upstream_ids[0] if relay.upstream_ids else (relay.attempts[0] if relay.attempts else None)
    msg = _ask(ctx, relay, nxt, cause)
    _put(
        ctx,
        msgspec.structs.replace(
            relay,
            state="waiting",
            to=nxt,
            hop_first=msg_id(msg),
            tries=1,
            sent_tick=ctx.now,
            current=[msg_id(msg)],
            attempts=[*relay.attempts, msg_id(msg)],
        ),
    )


def _ask(ctx: Ctx, relay: Relay, to: str, cause: MsgId | None) -> LocateRequest:
    return ctx.send(
        LocateRequest,
        to=to,
        origin=relay.origin,
        object=relay.object,
        at_x=relay.at[0] if relay.at else None,
        at_y=relay.at[1] if relay.at else None,
        visited=list(relay.visited),
        hops=relay.hops + 1,
        cause=cause,
        exclude=relay.exclude,
    )


def on_request(ctx: Ctx, msg: LocateRequest) -> None:
    """Handle a LocateRequest addressed to this creature: start a relay, or recognise a retry."""
    ctx.charge(COST_PRECONDITION + COST_ITEM * (len(ctx.mem.relays) + len(ctx.mem.answers) + len(msg.visited)))
    mid = msg_id(msg)
    for r in ctx.mem.relays:
        if r.upstream == msg.sender and msg.cause is not None and (msg.cause in r.upstream_ids or msg.cause == r.link):
            _put(ctx, msgspec.structs.replace(r, upstream_ids=[*r.upstream_ids, mid]))
            return
    for a in ctx.mem.answers:
        if a.upstream == msg.sender and msg.cause is not None and msg.cause in a.upstream_ids:
            # The asker never heard this reply: send it again, linked to the retry.
            ctx.send(
                LocateReply,
                to=a.upstream,
                cause=mid,
                found=a.found,
                object=a.object,
                x=a.x,
                y=a.y,
                by=a.by,
                hops=a.hops,
                reason=a.reason,
                held=a.held,
            )
            return
    if len(ctx.mem.relays) >= MAX_RELAYS:
        return  # the asker times out and tries the next creature
    at = (msg.at_x, msg.at_y) if msg.at_x is not None and msg.at_y is not None else None
    link = msg.cause if msg.cause is not None and msg.cause.sender == msg.sender else None
    visited = list(msg.visited) if ctx.me in msg.visited else [*msg.visited, ctx.me]
    relay = Relay(
        key=ctx.mem.next_key,
        started=ctx.now,
        origin=msg.origin,
        upstream=msg.sender,
        upstream_ids=[mid],
        object=msg.object,
        at=at,
        visited=visited,
        hops=msg.hops,
        state="sense" if ctx.p.has_vision else "waiting",
        link=link,
        exclude=msg.exclude,
    )
    _add(ctx, relay)
    if msg.object is None and at is None:
        _finish(ctx, relay, False, reason="bad_request")
    elif not ctx.p.has_vision:
        _advance(ctx, relay)


def on_reply(ctx: Ctx, msg: LocateReply) -> None:
    """Handle a LocateReply addressed to this creature: pass it back along the chain, or keep waiting."""
    ctx.charge(COST_PRECONDITION + COST_ITEM * len(ctx.mem.relays))
    for r in ctx.mem.relays:
        if r.state != "waiting" or msg.cause not in r.attempts:
            continue
        if msg.found:
            _learn_seer(ctx, msg.by)
            _finish(ctx, r, True, msg.object or r.object, msg.x, msg.y, msg.by, msg.hops, held=msg.held)
        elif msg.cause in r.current:
            _finish(ctx, r, False, r.object, by=msg.by, hops=msg.hops, reason=msg.reason)
        else:
            # A late failure from a hop given up on: keep what it saw, but the current hop may still succeed.
            _put(ctx, msgspec.structs.replace(r, obstructed=sorted(set(r.obstructed) | set(_names(msg.reason)))))
        return


def _matching(results: list[VisionResult], kind: str) -> VisionResult | None:
    for res in results:
        if res.request == kind:
            return res
    return results[0] if results else None


def on_vision(ctx: Ctx) -> None:
    """Use the answer to the vision request issued last tick."""
    ctx.charge(COST_VISION * len(ctx.obs.vision))
    key = ctx.mem.sensing
    if key < 0:
        return
    ctx.update(sensing=-1)
    relay = _find(ctx, key)
    if relay is None or relay.state != "sensing":
        return
    res = _matching(list(ctx.obs.vision), "locate" if relay.object is not None else "identify")
    if res is not None and res.found:
        obj = res.object if res.object is not None else relay.object
        _finish(ctx, relay, True, obj, res.x, res.y, ctx.me, relay.hops, held=res.held)
        return
    if res is None or res.reason in ("moving", "no_answer", ""):
        # Vision was only unavailable: look again, and pass the request on if it stays unavailable.
        relay = msgspec.structs.replace(relay, state="sense", sense_tries=relay.sense_tries + 1)
        if relay.sense_tries < SENSE_TRIES:
            _put(ctx, relay)
            return
    elif res.reason == OBSTRUCTED or res.obstructed_by:
        relay = msgspec.structs.replace(
            relay, blocked=True, obstructed=sorted(set(relay.obstructed) | set(res.obstructed_by))
        )
    _advance(ctx, msgspec.structs.replace(relay, state="waiting"))


def maintain(ctx: Ctx) -> None:
    """Per-tick chain upkeep: hop timeouts and retries, dead hops, and at most one new vision request.

    Each relay's check must fit the ops budget; when one does not, it and the rest (and the vision
    request) wait for the next tick, whose timers then fire a tick late.
    """
    for r in list(ctx.mem.relays):
        if not ctx.affords(COST_PRECONDITION, ctx.send_reserve):
            ctx.upkeep_waited = True
            return
        ctx.charge(COST_PRECONDITION)
        relay = _find(ctx, r.key)
        if relay is None:
            continue
        if relay.upstream is not None and relay.upstream not in ctx.roster:
            _drop(ctx, relay.key)  # whoever asked is gone (dead, or restarting as another incarnation)
        elif ctx.now - relay.started > RELAY_TTL or ctx.now < relay.started:
            _finish(ctx, relay, False, relay.object, reason="timeout")
        elif relay.state == "waiting" and relay.to is not None:
            gone = relay.to not in ctx.roster
            if not gone and relay.current and relay.current[-1].seq in ctx.unsent:
                # Still held back by the radio's byte budget: the hop's wait starts when it really goes out.
                _put(ctx, msgspec.structs.replace(relay, sent_tick=ctx.now))
                continue
            if not gone and ctx.now - relay.sent_tick < HOP_TIMEOUT:
                continue
            if not gone and relay.tries <= HOP_RETRIES:
                # Same content, new seq, linked to the first attempt of this hop.
                msg = _ask(ctx, relay, relay.to, relay.hop_first)
                mid = msg_id(msg)
                _put(
                    ctx,
                    msgspec.structs.replace(
                        relay,
                        tries=relay.tries + 1,
                        sent_tick=ctx.now,
                        current=[*relay.current, mid],
                        attempts=[*relay.attempts, mid],
                    ),
                )
            else:
                _advance(ctx, msgspec.structs.replace(relay, visited=[*relay.visited, relay.to]))
    if ctx.mem.sensing >= 0 or not ctx.p.has_vision:
        return
    for relay in ctx.mem.relays:
        ctx.charge(COST_ITEM)
        if relay.state != "sense":
            continue
        if relay.object is not None:
            ctx.sense.append(SenseRequest("locate", object=relay.object))
        elif relay.at is not None:
            ctx.sense.append(SenseRequest("identify", x=relay.at[0], y=relay.at[1], exclude=relay.exclude))
        else:
            continue
        _put(ctx, msgspec.structs.replace(relay, state="sensing"))
        ctx.update(sensing=relay.key)
        return
