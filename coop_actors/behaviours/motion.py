"""Round-creature motion: :sense, :feel-force, :runaway (averaged with purpose), :move, :turn, :wander."""

from __future__ import annotations

import hashlib
import math

from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Note
from coop_actors.behaviours.persona import Persona
from coop_actors.behaviours.tunables import (
    COST_NOTE,
    COST_PING,
    COST_RING,
    DETOUR_DISTANCE,
    OBSTACLE_MEMORY,
    WANDER_EVERY,
)
from protocol.messages import Ping
from protocol.wire import to_degrees, to_int16

__all__ = [
    "average",
    "bearing",
    "distance",
    "escape",
    "feel_force",
    "hold_course",
    "move",
    "obstacle_point",
    "record_obstacle",
    "round_half_up",
    "runaway",
    "sense",
    "start_detour",
    "turn",
    "wander",
    "wander_direction",
]


def distance(a: tuple[float, float], b: tuple[float, float]) -> float:
    """Euclidean distance between two points."""
    return math.hypot(b[0] - a[0], b[1] - a[1])


def bearing(frm: tuple[float, float], to: tuple[float, float]) -> int:
    """World-frame direction (degrees CCW, 0..359) from one point to another."""
    return to_degrees(math.degrees(math.atan2(to[1] - frm[1], to[0] - frm[0])))


def round_half_up(value: float) -> int:
    """Round to the nearest integer, halves upward (speeds are integers on the wire)."""
    return math.floor(value + 0.5)


def obstacle_point(xy: tuple[int, int], ping: Ping) -> tuple[int, int]:
    """The obstacle's estimated point: the creature's coords plus the ping distance along its angle."""
    a = math.radians(ping.angle)
    return (to_int16(xy[0] + ping.distance * math.cos(a)), to_int16(xy[1] + ping.distance * math.sin(a)))


def escape(ping: Ping, caution_speed: float) -> tuple[int, int]:
    """The angle and speed of escape: straight away from the obstruction at caution speed."""
    return (ping.angle + 180) % 360, round_half_up(caution_speed)


def average(escape_angle: int, escape_speed: float, purpose_angle: int, purpose_speed: float) -> tuple[int, int]:
    """Circular mean of escape and purpose angles and mean of their speeds; opposite angles turn left of purpose."""
    e, p = escape_angle % 360, purpose_angle % 360
    speed = round_half_up((escape_speed + purpose_speed) / 2)
    if (e - p) % 360 == 180:
        # The mean of two opposite directions is undefined; sidestep to the left (CCW) of purpose.
        return (p + 90) % 360, speed
    ex, ey = math.cos(math.radians(e)), math.sin(math.radians(e))
    px, py = math.cos(math.radians(p)), math.sin(math.radians(p))
    return to_degrees(math.degrees(math.atan2(ey + py, ex + px))), speed


def record_obstacle(ctx: Ctx, ping: Ping) -> None:
    """Note an UNKNOWN obstacle in obstacle-memory, forgetting the old notes after every 12 sensings."""
    notes = ctx.mem.notes
    if ctx.mem.sensings > 0 and ctx.mem.sensings % OBSTACLE_MEMORY == 0:
        # Clearing before the new note keeps "the last obstacle recorded" always at hand.
        notes = []
    ox, oy = obstacle_point(ctx.xy, ping)
    ctx.charge(COST_NOTE * (len(notes) + 1))
    ctx.update(notes=[*notes, Note("UNKNOWN", ctx.obs.x, ctx.obs.y, ox, oy)], sensings=ctx.mem.sensings + 1)


def sense(ctx: Ctx) -> Ping | None:
    """:sense — read the proximity ring (already filtered by the caller if it must be). Never skipped."""
    ping = ctx.obs.proximity
    ctx.charge(COST_RING if ping is None else COST_RING + COST_PING)
    return ping


def turn(ctx: Ctx, heading: int) -> None:
    """:turn to an absolute direction."""
    ctx.heading = heading % 360


def move(ctx: Ctx, heading: int, speed: int) -> None:
    """:move — turn to heading and advance speed units this tick."""
    turn(ctx, heading)
    ctx.speed = max(0, speed)


def runaway(ctx: Ctx, ping: Ping, purpose: tuple[int, float] | None = None) -> None:
    """:runaway — move away from the obstruction, averaged with the purpose (angle, speed) if there is one."""
    angle, speed = escape(ping, ctx.p.caution_speed)
    if purpose is not None:
        angle, speed = average(angle, ctx.p.caution_speed, purpose[0], purpose[1])
    move(ctx, angle, speed)


def feel_force(ctx: Ctx, ping: Ping | None) -> bool:
    """:feel-force — run away at caution speed if something is within range; True if it did."""
    if ping is None:
        return False
    runaway(ctx, ping)
    return True


def hold_course(ctx: Ctx, ping: Ping | None) -> None:
    """The tick's plan could not be afforded: :feel-force if something is in range, else keep the last heading.

    The speed is caution speed at most, and no more than the creature moved last tick, so a creature
    that stood still (a beacon, a retriever waiting at its target) stays still.
    """
    ctx.degraded = True
    ctx.plan = "over-budget"
    if feel_force(ctx, ping):
        return
    ctx.heading = None  # the body keeps its heading
    ctx.speed = max(0, min(ctx.obs.speed, round_half_up(ctx.p.caution_speed)))


def wander_direction(persona: Persona, tick: int) -> int:
    """A reproducible pseudo-random direction from (seed, name, incarnation, tick)."""
    key = f"{persona.seed}/{persona.name}/{persona.inc}/{tick}".encode()
    return int.from_bytes(hashlib.blake2b(key, digest_size=4).digest(), "big") % 360


def wander(ctx: Ctx) -> None:
    """:wander — head in the target-direction, choosing a new one every WANDER_EVERY ticks."""
    if ctx.now - ctx.mem.wander_tick >= WANDER_EVERY or ctx.now < ctx.mem.wander_tick:
        ctx.update(wander_dir=wander_direction(ctx.p, ctx.now), wander_tick=ctx.now)
    move(ctx, ctx.mem.wander_dir, round_half_up(ctx.p.speed))


def start_detour(ctx: Ctx, ox: int, oy: int) -> None:
    """Step aside from a jam at (ox, oy): a waypoint DETOUR_DISTANCE off to one side, alternating sides.

    The escape a potential field needs from a local minimum: help did not clear the way, so the
    creature leaves it for a while and comes at its target again from elsewhere. The work area is a
    disc about the origin, so a side that heads for its rim gives way to the other. Deterministic.
    """
    here = ctx.xy
    towards = bearing(here, (ox, oy))
    sides = (90, -90) if ctx.mem.detours % 2 == 0 else (-90, 90)
    points = []
    for side in sides:
        a = math.radians(towards + side)
        points.append((round(here[0] + DETOUR_DISTANCE * math.cos(a)), round(here[1] + DETOUR_DISTANCE * math.sin(a))))
    x, y = points[0]
    if math.hypot(x, y) > math.hypot(*here) + DETOUR_DISTANCE / 2:
        x, y = points[1]
    ctx.update(detour=(x, y), detour_tick=ctx.now, detours=ctx.mem.detours + 1, marks=[])
    ctx.event("detour", x=x, y=y)
