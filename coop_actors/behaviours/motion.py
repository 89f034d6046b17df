"""Round-creature motion: :sense, :feel-force, :runaway (averaged with purpose), :move, :turn, :wander."""

from __future__ import annotations

import hashlib
import math

from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Note
from coop_actors.behaviours.persona import Persona
from coop_actors.behaviours.tunables import COST_PING, OBSTACLE_MEMORY, WANDER_EVERY
from protocol.messages import Ping
from protocol.wire import to_degrees, to_int16

__all__ = [
    "average",
    "bearing",
    "distance",
    "escape",
    "feel_force",
    "move",
    "obstacle_point",
    "record_obstacle",
    "round_half_up",
    "runaway",
    "sense",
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
    ctx.update(notes=[*notes, Note("UNKNOWN", ctx.obs.x, ctx.obs.y, ox, oy)], sensings=ctx.mem.sensings + 1)


def sense(ctx: Ctx) -> Ping | None:
    """:sense — read the proximity ring (already filtered by the caller if it must be)."""
    ping = ctx.obs.proximity
    if ping is not None:
        ctx.charge(COST_PING)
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


def wander_direction(persona: Persona, tick: int) -> int:
    """A reproducible pseudo-random direction from (seed, name, incarnation, tick)."""
    key = f"{persona.seed}/{persona.name}/{persona.inc}/{tick}".encode()
    return int.from_bytes(hashlib.blake2b(key, digest_size=4).digest(), "big") % 360


def wander(ctx: Ctx) -> None:
    """:wander — head in the target-direction, choosing a new one every WANDER_EVERY ticks."""
    if ctx.now - ctx.mem.wander_tick >= WANDER_EVERY or ctx.now < ctx.mem.wander_tick:
        ctx.update(wander_dir=wander_direction(ctx.p, ctx.now), wander_tick=ctx.now)
    move(ctx, ctx.mem.wander_dir, round_half_up(ctx.p.speed))
