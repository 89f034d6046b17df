"""A creature's space map (the paper's future work): what it knows of objects and free space, and from whom.

Entries come from the creature's own ring, from every locate answer it hears (beacons' vision, sent
to anyone), and from MapReport broadcasts of what moved. The merge rules, in order:

1. Newer beats older: an entry about an object is replaced only by news seen at a later tick.
2. Its own sensing wins: at the same tick its own knowledge stands, and a ring that finds nothing where
   an entry says something is leaves a tombstone (``gone``) that only newer news lifts.
3. A named entry absorbs the unnamed ring returns around it (the obstacle is identified).

Every change is an event (``map_update``, ``map_forget``) naming the message it came from, so the
checkers can rebuild the map from the trace and hold it to the world's history.
"""

from __future__ import annotations

import math
from typing import Any

import msgspec

from coop_actors.behaviours.context import Ctx, msg_id
from coop_actors.behaviours.memory import Entry, Nav
from coop_actors.behaviours.motion import distance, obstacle_point
from coop_actors.behaviours.tunables import (
    COST_ITEM,
    MAP_GUESS,
    MAP_MAX,
    MAP_MERGE,
    MAP_OBJECT,
    MAP_UNNAMED_TTL,
)
from protocol.messages import LocateReply, MapReport, Ping, RfMsg

__all__ = ["Entry", "Nav", "contradicts", "feed_message", "feed_ring", "obstacles", "take"]


def _nav(ctx: Ctx) -> Nav:
    return ctx.mem.nav if ctx.mem.nav is not None else Nav()


def _fields(e: Entry, reason: str) -> dict[str, Any]:
    """An entry as a map event's fields: where, how big, seen when and by whom, and the message it came from."""
    fields: dict[str, Any] = {"x": e.x, "y": e.y, "size": e.r, "seen": e.seen, "by": e.by, "reason": reason}
    if e.name is not None:
        fields["object"] = e.name
    if e.src is not None:
        fields["cause"] = e.src
    return fields


def _older(old: Entry, new: Entry) -> bool:
    """Whether `new` loses to `old`: it was seen earlier, or at the same tick by someone else (own sensing wins)."""
    return old.seen > new.seen or (old.seen == new.seen and old.src is None and new.src is not None)


def take(ctx: Ctx, new: Entry, reason: str) -> bool:
    """Merge one named entry into the map by the rules above; True if the map changed."""
    nav = _nav(ctx)
    ctx.charge(COST_ITEM * (len(nav.entries) + 1))
    old = next((e for e in nav.entries if e.name == new.name), None)
    if old is not None and _older(old, new):
        return False
    absorbed = [
        e
        for e in nav.entries
        if e.name is None and e.seen <= new.seen and distance((e.x, e.y), (new.x, new.y)) <= new.r + MAP_MERGE
    ]
    kept = [e for e in nav.entries if e is not old and e not in absorbed]
    _store(ctx, msgspec.structs.replace(nav, entries=[*kept, new]))
    for e in absorbed:
        ctx.event("map_forget", **_fields(e, "identified"))
    ctx.event("map_forget" if new.gone else "map_update", **_fields(new, reason))
    return True


def _store(ctx: Ctx, nav: Nav) -> None:
    """Keep the map at MAP_MAX entries: the oldest unnamed returns go first, then the oldest of the rest."""
    entries = nav.entries
    while len(entries) > MAP_MAX:
        unnamed = [e for e in entries if e.name is None]
        victim = min(unnamed or entries, key=lambda e: e.seen)
        entries = [e for e in entries if e is not victim]
        ctx.event("map_forget", **_fields(victim, "full"))
    ctx.update(nav=msgspec.structs.replace(nav, entries=entries))


def feed_message(ctx: Ctx, msg: RfMsg) -> None:
    """What a heard message tells the map: a locate answer that found something, or a report of what moved."""
    if isinstance(msg, LocateReply):
        if msg.found and msg.object is not None and msg.by is not None:
            r = _known_size(ctx, msg.object)
            take(ctx, Entry(msg.object, msg.x, msg.y, r, msg.tick, msg.by, msg_id(msg)), "located")
    elif isinstance(msg, MapReport):
        r = msg.size or _known_size(ctx, msg.object)
        if take(ctx, Entry(msg.object, msg.to_x, msg.to_y, r, msg.seen, msg.sender, msg_id(msg)), "reported"):
            _free(ctx, (msg.from_x, msg.from_y), msg.seen, r)


def _known_size(ctx: Ctx, name: str) -> int:
    e = next((e for e in _nav(ctx).entries if e.name == name), None)
    return e.r if e is not None else MAP_OBJECT


def _free(ctx: Ctx, at: tuple[int, int], seen: int, r: int) -> None:
    """Space an object left: unnamed returns there, older than the news, are forgotten."""
    nav = _nav(ctx)
    gone = [e for e in nav.entries if e.name is None and e.seen < seen and distance((e.x, e.y), at) <= r + MAP_MERGE]
    if gone:
        ctx.update(nav=msgspec.structs.replace(nav, entries=[e for e in nav.entries if e not in gone]))
        for e in gone:
            ctx.event("map_forget", **_fields(e, "moved_away"))


def feed_ring(ctx: Ctx) -> None:
    """What the creature's own ring and arm tell the map this tick (before the plan uses it)."""
    if ctx.mem.nav is None:
        ctx.update(nav=Nav())
    nav = _nav(ctx)
    ping = ctx.obs.proximity
    reach = ctx.p.range_factor * ctx.p.radius
    here = ctx.xy
    ctx.charge(COST_ITEM * len(nav.entries))
    kept: list[Entry] = []
    dropped: list[tuple[Entry, str]] = []
    for e in nav.entries:
        if e.gone or (e.name is not None and e.name in (ctx.obs.holding, nav.held)):  # the ring ignores the tow
            kept.append(e)
        elif contradicts(here, reach, ping, e):
            dropped.append((e, "contradicted"))  # the ring reaches past its centre and finds nothing there
        elif e.name is None and ctx.now - e.seen > MAP_UNNAMED_TTL:
            dropped.append((e, "aged"))  # an old return may have been a creature passing: let it go
        else:
            kept.append(e)
    if dropped:
        ctx.update(nav=msgspec.structs.replace(nav, entries=kept))
        for e, why in dropped:
            if e.name is not None:
                take(ctx, msgspec.structs.replace(e, seen=ctx.now, by=ctx.me, src=None, gone=True), why)
            else:
                ctx.event("map_forget", **_fields(e, why))
    if ping is not None:
        _sensed(ctx, obstacle_point(here, ping), ping.angle)
    _track_arm(ctx)


def contradicts(here: tuple[int, int], reach: float, ping: Ping | None, e: Entry) -> bool:
    """Whether a ring of this reach, reading `ping` here, says nothing is at the entry's centre."""
    d = distance(here, (e.x, e.y))
    return d + 2 < reach and (ping is None or ping.distance > d + 2)


def _sensed(ctx: Ctx, point: tuple[int, int], angle: int) -> None:
    """One ring return: refresh the entry it belongs to, or add an unnamed one just beyond the surface it hit."""
    if ctx.p.area > 0 and math.hypot(*point) >= ctx.p.area - 3:
        return  # the work area's rim, not an obstacle
    nav = _nav(ctx)
    a = math.radians(angle)
    centre = (round(point[0] + MAP_GUESS * math.cos(a)), round(point[1] + MAP_GUESS * math.sin(a)))
    for e in nav.entries:
        if not e.gone and e.name is not None and distance(point, (e.x, e.y)) <= e.r + MAP_MERGE:
            return  # a known object
    near = [e for e in nav.entries if e.name is None and distance(centre, (e.x, e.y)) <= MAP_MERGE]
    if near:
        fresh = msgspec.structs.replace(near[0], seen=ctx.now)
        ctx.update(nav=msgspec.structs.replace(nav, entries=[fresh if e is near[0] else e for e in nav.entries]))
        return
    new = Entry(None, centre[0], centre[1], MAP_GUESS, ctx.now, ctx.me)
    _store(ctx, msgspec.structs.replace(nav, entries=[*nav.entries, new]))
    ctx.event("map_update", **_fields(new, "sensed"))


def _track_arm(ctx: Ctx) -> None:
    """Follow what the arm holds; when it lets go, the map learns where the tow lies and the co-op is told."""
    nav = _nav(ctx)
    holding = ctx.obs.holding
    if holding == nav.held:
        return
    if nav.held is not None:
        off = nav.held_off
        at = (ctx.obs.x + off[0], ctx.obs.y + off[1])
        r = _known_size(ctx, nav.held)
        task = ctx.mem.task
        what = (
            "delivered"
            if nav.held_kind == "retrieve" and task is None
            else "moved"
            if nav.held_kind == "help"
            else "dropped"
        )
        ctx.update(nav=msgspec.structs.replace(nav, held=None, held_from=None))
        take(ctx, Entry(nav.held, at[0], at[1], r, ctx.now, ctx.me), what)
        frm = nav.held_from or at
        ctx.send(
            MapReport,
            object=nav.held,
            from_x=frm[0],
            from_y=frm[1],
            to_x=at[0],
            to_y=at[1],
            what=what,
            size=r,
            seen=ctx.now,
        )
        nav = _nav(ctx)
    if holding is not None:
        task = ctx.mem.task
        known = next((e for e in nav.entries if e.name == holding and not e.gone), None)
        frm = (known.x, known.y) if known is not None else task.target if task is not None and task.target else ctx.xy
        off = (
            task.tow_offset
            if task is not None and task.tow_offset is not None
            else (frm[0] - ctx.obs.x, frm[1] - ctx.obs.y)
        )
        kind = task.kind if task is not None else ""
        ctx.update(nav=msgspec.structs.replace(nav, held=holding, held_from=frm, held_off=off, held_kind=kind))


def obstacles(ctx: Ctx, exclude: set[str]) -> list[Entry]:
    """The entries a path must go around: everything present but what is named in `exclude`."""
    return [e for e in _nav(ctx).entries if not e.gone and (e.name is None or e.name not in exclude)]
