"""Sensing for a creature with an arm, :move-to and :see-if-stalled (the paper's "Getting Stuck")."""

from __future__ import annotations

import math

import coop_actors.behaviours.help as help
import coop_actors.behaviours.locate as locate
import coop_actors.behaviours.navigate as navigate
from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Mark
from coop_actors.behaviours.motion import (
    bearing,
    distance,
    feel_force,
    move,
    obstacle_point,
    record_obstacle,
    round_half_up,
    runaway,
    sense,
)
from coop_actors.behaviours.tunables import (
    COST_MARK,
    COST_PING,
    DETOUR_TICKS,
    MAX_MARKS,
    RETRIEVE_SPEED,
    STUCK_DISTANCE,
    STUCK_TIME,
    TOW_MARGIN,
)
from protocol.messages import ArmCommand, Ping

__all__ = ["is_stuck", "move_to", "relevant_ping"]


def _bump(ctx: Ctx) -> Ping | None:
    """A platform told to make an unobstructed move that did not move hit something its ring cannot see (a tow)."""
    m = ctx.mem
    if (
        ctx.obs.moved
        or m.marks_target is None
        or not m.marks
        or m.marks[-1].tick != ctx.now - 1
        or min(m.marks[-1].dist, ctx.p.speed) < 1  # it was not told to move a whole unit
    ):
        return None
    return Ping(angle=bearing(ctx.xy, m.marks_target), distance=min(65535, round_half_up(ctx.p.radius)))


def _tow_ping(ctx: Ctx, ping: Ping | None) -> Ping | None:
    """The ring's reading about the tow, if it is the nearer obstruction, as a ping to run away from.

    The obstacle is noted where it is; the ping returned points at the tow's contact as seen from
    the tow, so that :runaway moves the tow (not just the body) clear of it. Only a tow about to
    touch counts: the ring's wider margin would keep a tow from ever coming close to anything.
    """
    tow = ctx.obs.tow_proximity if ctx.obs.holding is not None else None
    if tow is None or tow.gap > TOW_MARGIN or (ping is not None and ping.distance - ctx.p.radius <= tow.gap):
        return None
    ctx.charge(COST_PING)
    record_obstacle(ctx, Ping(angle=tow.angle, distance=tow.distance))
    return Ping(angle=(tow.away + 180) % 360, distance=tow.distance)


def relevant_ping(ctx: Ctx) -> Ping | None:
    """:sense for a creature with an arm, augmented for the tow; a ping at the target is no obstacle."""
    ping = sense(ctx)
    towed = _tow_ping(ctx, ping)
    if towed is not None:
        return towed
    if ping is None:
        ping = _bump(ctx)
        if ping is not None:
            ctx.charge(COST_PING)
            record_obstacle(ctx, ping)
        return ping
    task = ctx.mem.task
    target = task.target if task is not None and task.kind != "move" and not task.grasped else None
    # The target itself: the arm must get within reach of it, so it cannot be run away from. Any object the
    # arm can grab from contact has its surface within arm_length - radius of its centre.
    if target is not None and distance(obstacle_point(ctx.xy, ping), target) <= ctx.p.arm_length - ctx.p.radius:
        return None
    record_obstacle(ctx, ping)
    return ping


def is_stuck(marks: list[Mark], now: int, dist: float) -> bool:
    """:see-if-stalled — too little progress over STUCK_TIME ticks, or no unobstructed :move-to for too long."""
    if not marks:
        return False
    if now - marks[-1].tick > STUCK_TIME:
        return True
    old = [m for m in marks if m.tick <= now - STUCK_TIME]
    return bool(old) and abs(dist - old[-1].dist) < STUCK_DISTANCE


def _kept(marks: list[Mark], now: int) -> list[Mark]:
    """Drop records older than the newest one that is at least STUCK_TIME old (it is the reference)."""
    old = [i for i, m in enumerate(marks) if m.tick <= now - STUCK_TIME]
    start = old[-1] if old else 0
    return marks[start:][-MAX_MARKS:]


def move_to(ctx: Ctx, target: tuple[int, int], ping: Ping | None) -> None:
    """:move-to target: local sensing; if obstructed, :see-if-stalled then runaway averaged with purpose."""
    r = ctx.mem.rescue
    if r is not None and r.helper is not None:
        # Blocked with help on the way: sit and wait, but stay out of trouble.
        ctx.plan = "waiting-for-help"
        feel_force(ctx, ping)
        return
    if ctx.mem.detour is not None:
        if distance(ctx.xy, ctx.mem.detour) < 2 * RETRIEVE_SPEED or ctx.now - ctx.mem.detour_tick > DETOUR_TICKS:
            ctx.update(detour=None, marks=[])  # aside, or long enough: come at the target again
        else:
            target = ctx.mem.detour
    if r is None:
        target = navigate.waypoint(ctx, target)  # the paper's co-op: the target itself
    dist = distance(ctx.xy, target)
    if ctx.mem.marks_target != target or ctx.now - ctx.mem.last_move_to > 1 or ctx.now < ctx.mem.last_move_to:
        # A new target or a gap in :move-tos: the old history says nothing about progress now.
        ctx.update(marks=[Mark(dist, ctx.now)], marks_target=target)
    ctx.update(last_move_to=ctx.now)
    purpose = bearing(ctx.xy, target)
    speed = min(ctx.p.speed, dist)
    if ping is not None:
        ctx.charge(COST_MARK * len(ctx.mem.marks))
        if r is None and is_stuck(ctx.mem.marks, ctx.now, dist):
            note = ctx.mem.notes[-1] if ctx.mem.notes else None
            _stuck(ctx, (note.ox, note.oy) if note is not None else obstacle_point(ctx.xy, ping), dist)
            if ctx.mem.task is None:
                return
        runaway(ctx, ping, (purpose, speed))
        return
    ctx.charge(COST_MARK * (len(ctx.mem.marks) + 1))
    if r is None and ctx.obs.holding is not None and is_stuck(ctx.mem.marks, ctx.now, dist):
        # Nothing in the ring and no progress while towing: what blocks is at the tow, which the ring
        # is mounted to ignore. The helper's vision is asked about the tow's spot (the tow itself excluded).
        _stuck(ctx, _tow_point(ctx), dist)
        if ctx.mem.task is None:
            return
    move(ctx, purpose, round_half_up(speed))
    ctx.update(marks=_kept([*ctx.mem.marks, Mark(dist, ctx.now)], ctx.now))
    if r is not None and dist < r.dist - 2 * STUCK_DISTANCE:
        help.withdraw(ctx)  # it got free on its own before anyone came


def _tow_point(ctx: Ctx) -> tuple[int, int]:
    """Where the arm holds the tow: arm's length out along the arm's direction."""
    a = math.radians(ctx.obs.arm_direction)
    return round(ctx.xy[0] + ctx.p.arm_length * math.cos(a)), round(ctx.xy[1] + ctx.p.arm_length * math.sin(a))


def _stuck(ctx: Ctx, at: tuple[int, int], dist: float) -> None:
    """:see-if-stalled said stuck with the obstacle near `at`: ask for help (a helper lets go or gives up)."""
    ctx.event("stuck", x=at[0], y=at[1])
    task = ctx.mem.task
    if task is not None and task.kind == "help":
        # A helper never asks for help itself: chains of helpers waiting on helpers only grow the
        # jam. Stuck on its way home it has already pulled the obstacle out of the helped
        # creature's way and lets go there; stuck on its way to the obstacle it reroutes once, then
        # gives up the help.
        if task.grasped and ctx.obs.holding is not None:
            help.end_task(ctx, "help_done", reason="released_on_the_way")
            ctx.arm = ArmCommand(extend=False, release=True)
        elif not task.rerouted and not task.grasped:
            # Stuck on its way out: what blocks it stands between it and the obstacle (two objects 10 apart
            # jam the way in), so it is in the way too. Once per help, the helper clears that one first:
            # it identifies what is at the spot and tows it clear; the helped creature asks again if need be.
            if task.locate_key >= 0:
                locate.cancel_own(ctx, task.locate_key)
            ctx.set_task(object=None, target=None, located_tick=-1, help_at=at, rerouted=True, refusals=0)
            ctx.set_task(locate_key=locate.start_own(ctx, at=at, exclude=task.spare))
            ctx.update(marks=[], marks_target=None)
        else:
            help.end_task(ctx, "help_done", reason="stuck")
        return
    help.request_help(ctx, at[0], at[1], dist)
