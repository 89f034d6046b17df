"""Robot faults applied by the world (pure): sensing before a creature sees it, acts before the step, power after.

Each decision comes from ``protocol.robot``'s hash of (seed, creature, incarnation, tick, kind, index) and
is told as a ``robot_fault`` event (reason: the kind; hops: the index; x: a magnitude), so a trace holds
every one and a checker can recompute it. With no robot faults every function returns what it was given.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from msgspec import structs

from protocol.messages import Act, ArmCommand, Command, Event, Observation, Ping, VisionResult
from protocol.robot import RobotFaults, RobotPlan, robot_draw, robot_gauss
from protocol.wire import to_int16
from world_service.state import Body, WorldState, find_body

__all__ = ["Power", "RobotWorld", "act_faults", "drain", "motor_stalled", "sense_faults"]


def _fault(tick: int, name: str, kind: str, index: int = 0, x: float | None = None, obj: str | None = None) -> Event:
    return Event(
        tick=tick,
        kind="robot_fault",
        creature=name,
        reason=kind,
        hops=index or None,
        x=None if x is None else to_int16(x),
        object=obj,
    )


# ---------------------------------------------------------------- sensing

_Who = tuple[int, str, int, int]  # seed, creature, incarnation, tick: what every draw of one creature's tick keys on


def _sonar(f: RobotFaults, d: _Who, me: Body, ring: Ping | None) -> tuple[Ping | None, Event | None]:
    seed, name, inc, t = d
    if ring is not None:
        if f.sonar_miss and robot_draw(seed, name, inc, t, "sonar_miss") < f.sonar_miss:
            return None, _fault(t, name, "sonar_miss", x=ring.distance)
        if f.sonar_noise:
            noise = round(f.sonar_noise * robot_gauss(seed, name, inc, t, "sonar_noise"))
            if noise:
                dist = min(65535, max(0, ring.distance + noise))
                return Ping(angle=ring.angle, distance=dist), _fault(t, name, "sonar_noise", x=noise)
        return ring, None
    if f.sonar_phantom and robot_draw(seed, name, inc, t, "sonar_phantom") < f.sonar_phantom:
        reach = me.range_factor * me.radius
        angle = int(robot_draw(seed, name, inc, t, "sonar_phantom", 1) * 360) % 360
        dist = round(me.radius + robot_draw(seed, name, inc, t, "sonar_phantom", 2) * max(0.0, reach - me.radius))
        return Ping(angle=angle, distance=dist), _fault(t, name, "sonar_phantom", x=dist)
    return None, None


def _misread(state: WorldState, seen: str) -> str | None:
    """Another object of another class, the nearest to the one seen (None: no other class is known)."""
    o = next((x for x in state.objects if x.name == seen), None)
    if o is None:
        return None
    others = [(math.hypot(x.x - o.x, x.y - o.y), x.name) for x in state.objects if x.shape != o.shape]
    return min(others)[1] if others else None


def _vision(
    f: RobotFaults, d: _Who, me: Body, state: WorldState, i: int, v: VisionResult
) -> tuple[VisionResult, list[Event]]:
    seed, name, inc, t = d
    if f.vision_fail and robot_draw(seed, name, inc, t, "vision_fail", i) < f.vision_fail:
        failed = VisionResult(request=v.request, found=False, object=v.object if v.request == "locate" else None)
        failed = structs.replace(
            failed, x=v.x if v.request == "identify" else 0, y=v.y if v.request == "identify" else 0
        )
        return structs.replace(failed, reason="scan_failed"), [_fault(t, name, "vision_fail", i, obj=v.object)]
    if not v.found or v.object is None:
        return v, []
    events: list[Event] = []
    if f.vision_misread and robot_draw(seed, name, inc, t, "vision_misread", i) < f.vision_misread:
        if v.request == "locate":
            out = VisionResult(request="locate", found=False, object=v.object, reason="misrecognized")
            return out, [_fault(t, name, "vision_misread", i, obj=v.object)]
        other = _misread(state, v.object)
        if other is not None:
            events.append(_fault(t, name, "vision_misread", i, obj=v.object))
            v = structs.replace(v, object=other)
    if f.vision_bias or f.vision_noise:
        dx, dy = v.x - me.x, v.y - me.y
        dist = math.hypot(dx, dy)
        if dist > 0.0:
            err = f.vision_bias * dist + f.vision_noise * robot_gauss(seed, name, inc, t, "vision_range", i)
            x, y = to_int16(v.x + dx / dist * err), to_int16(v.y + dy / dist * err)
            if (x, y) != (v.x, v.y):
                events.append(_fault(t, name, "vision_range", i, x=err, obj=v.object))
                v = structs.replace(v, x=x, y=y)
    return v, events


def sense_faults(
    plan: RobotPlan, seed: int, state: WorldState, inc: int, obs: Observation
) -> tuple[Observation, list[Event]]:
    """One creature's observation as its faulty sensors give it (obs.to names it, obs.tick the tick)."""
    name, t = obs.to or "", obs.tick
    f = plan.of(name, t)
    me = find_body(state, name)
    if f.is_empty or me is None:
        return obs, []
    d = (seed, name, inc, t)
    events: list[Event] = []
    ring, ev = _sonar(f, d, me, obs.proximity)
    if ev is not None:
        events.append(ev)
    vision = []
    for i, v in enumerate(obs.vision):
        got, evs = _vision(f, d, me, state, i, v)
        vision.append(got)
        events.extend(evs)
    if not events:
        return obs, []
    return structs.replace(obs, proximity=ring, vision=vision), events


# ---------------------------------------------------------------- motors, arm and power


def motor_stalled(f: RobotFaults, seed: int, name: str, inc: int, tick: int) -> bool:
    """Whether the motors are stalled at `tick`: a stall drawn at any of the last stall_ticks ticks holds.

    A draw inside a stall extends it; each draw is one decision, told at its own tick.
    """
    return bool(f.stall) and any(
        s >= 1 and robot_draw(seed, name, inc, s, "stall") < f.stall for s in range(tick - f.stall_ticks + 1, tick + 1)
    )


@dataclass(slots=True)
class Power:
    """Each battery's charge, the one robot state the world keeps between ticks (plain data)."""

    charge: dict[str, float] = field(default_factory=dict)
    flat: set[str] = field(default_factory=set)

    def level(self, f: RobotFaults, name: str) -> float:
        return self.charge.setdefault(name, f.battery)


def _move_faults(f: RobotFaults, d: _Who, b: Body, act: Act) -> tuple[Act, list[Event]]:
    seed, name, inc, t = d
    events: list[Event] = []
    if f.stall and robot_draw(seed, name, inc, t, "stall") < f.stall:
        events.append(_fault(t, name, "stall", x=f.stall_ticks))
    if motor_stalled(f, seed, name, inc, t):
        return (structs.replace(act, speed=0) if act.speed else act), events
    if act.speed <= 0:
        return act, events
    speed = act.speed
    if f.slip and robot_draw(seed, name, inc, t, "slip") < f.slip:
        frac = 0.1 + 0.8 * robot_draw(seed, name, inc, t, "slip", 1)
        speed = max(0, math.floor(act.speed * frac))
        events.append(_fault(t, name, "slip", x=round(frac * 100)))
    heading = act.heading
    if f.drift:
        err = f.drift * robot_gauss(seed, name, inc, t, "drift")
        if round(err):
            heading = round((b.heading if heading is None else heading) + err) % 360
            events.append(_fault(t, name, "drift", x=err))
    if speed == act.speed and heading == act.heading:
        return act, events
    return structs.replace(act, speed=speed, heading=heading), events


def _arm_faults(f: RobotFaults, d: _Who, b: Body, act: Act) -> tuple[Act, list[Event]]:
    seed, name, inc, t = d
    arm = act.arm
    slips = b.holding is not None and f.tow_slip and robot_draw(seed, name, inc, t, "tow_slip") < f.tow_slip
    if slips and (arm is None or (arm.extend and not arm.release)):
        # The tow slips off: the arm lets go this tick and the object stays where it is.
        slipped = ArmCommand(extend=True, direction=None if arm is None else arm.direction, release=True)
        return structs.replace(act, arm=slipped), [_fault(t, name, "tow_slip", obj=b.holding)]
    grasping = arm is not None and arm.grasp is not None and arm.grasp != b.holding and f.grasp_fail
    if arm is not None and grasping and robot_draw(seed, name, inc, t, "grasp_fail") < f.grasp_fail:
        return structs.replace(act, arm=structs.replace(arm, grasp=None)), [
            _fault(t, name, "grasp_fail", obj=arm.grasp)
        ]
    return act, []


def act_faults(
    plan: RobotPlan,
    seed: int,
    state: WorldState,
    actions: Mapping[str, Act],
    incs: Mapping[str, int],
) -> tuple[dict[str, Act], list[Event]]:
    """The acts as the creatures' faulty motors and arms carry them out at tick state.tick + 1.

    A battery that ran flat stops its creature for good: the world kills it (``drain`` says which).
    """
    t = state.tick + 1
    out: dict[str, Act] = {}
    events: list[Event] = []
    for name, act in sorted(actions.items()):
        f = plan.of(name, t)
        b = find_body(state, name)
        if f.is_empty or b is None:
            out[name] = act
            continue
        d = (seed, name, incs.get(name, 1), t)
        act, moved = _move_faults(f, d, b, act)
        act, armed = _arm_faults(f, d, b, act)
        events.extend(moved + armed)
        out[name] = act
    return out, events


def drain(
    plan: RobotPlan, before: WorldState, after: WorldState, events: list[Event], power: Power, homes: Mapping[str, Body]
) -> list[Event]:
    """Charge each battery for the tick just stepped; returns the ``flat`` and ``recharged`` faults.

    Travel costs its distance (twice that with a tow), a grasp arm_cost. A creature back within its
    radius of where it started recharges when its plan allows it; one that runs flat is noted in
    power.flat, and the world stops it for good (a kill: its radio falls silent, its tow drops).
    """
    t = after.tick
    grasps = {e.creature for e in events if e.kind == "grasped"}
    out: list[Event] = []
    for b0, b1 in zip(before.bodies, after.bodies, strict=True):
        f = plan.of(b1.name, t)
        if not f.battery or not b1.alive:
            continue
        level = power.level(f, b1.name)
        moved = math.hypot(b1.x - b0.x, b1.y - b0.y)
        level -= moved * (2.0 if b1.holding is not None else 1.0)
        if b1.name in grasps:
            level -= f.arm_cost
        home = homes.get(b1.name)
        if f.recharge and home is not None and math.hypot(b1.x - home.x, b1.y - home.y) <= home.radius:
            if level < f.battery / 2:
                out.append(_fault(t, b1.name, "recharged", x=level))
            level = f.battery
            power.flat.discard(b1.name)
        elif level <= 0.0 and b1.name not in power.flat:
            power.flat.add(b1.name)
            out.append(_fault(t, b1.name, "flat"))
        power.charge[b1.name] = max(0.0, level)
    return out


class RobotWorld:
    """What the world keeps for robot faults between ticks: the batteries, the start poses, what it told."""

    def __init__(self, seed: int, start: WorldState) -> None:
        self.seed = seed
        self.power = Power()
        self.homes = {b.name: b for b in start.bodies}  # where each started: a fuel-bot's "gas station"
        self._sensed: set[tuple[str, int]] = set()
        self._stalls: dict[tuple[str, int], tuple[int, int]] = {}  # (creature, inc) -> its last loop stall (tick, k)
        self._held: dict[str, list[Command]] = {}  # commands waiting for a creature's stalled loop

    def stalled(self, name: str, inc: int, tick: int) -> bool:
        """Whether the creature's loop is stalled at tick (from the stall's tick through k - 1 after it)."""
        began = self._stalls.get((name, inc))
        return began is not None and began[0] <= tick < began[0] + began[1]

    def skips(self, name: str, inc: int, tick: int) -> bool:
        """Whether the creature's loop lets tick pass unseen (a stall that began before it)."""
        began = self._stalls.get((name, inc))
        return began is not None and began[0] < tick < began[0] + began[1]

    def hold_for_stalls(
        self, t: int, per: dict[str, list[Command]], incs: Mapping[str, int]
    ) -> dict[str, list[Command]]:
        """Commands for a creature whose stalled loop lets tick t pass unseen wait for the tick it acts on again.

        Its observation of t is never read: a command in it would be lost (a robot-fault campaign found one).
        """
        out: dict[str, list[Command]] = {}
        for name in sorted(set(per) | set(self._held)):
            inc = incs.get(name)
            if inc is not None and self.skips(name, inc, t):
                self._held[name] = self._held.get(name, []) + per.get(name, [])
                continue
            cmds = self._held.pop(name, []) + per.get(name, [])
            if cmds:
                out[name] = cmds
        return out

    def _loop_stall(self, f: RobotFaults, name: str, inc: int, tick: int) -> int:
        """The loop stall drawn at tick (0: none); a loop already stalled draws none."""
        began = self._stalls.get((name, inc))
        if began is not None and began[0] == tick:
            return began[1]  # a resend of the tick: the same decision
        if not f.loop_stall or self.stalled(name, inc, tick):
            return 0
        if robot_draw(self.seed, name, inc, tick, "loop_stall") >= f.loop_stall:
            return 0
        self._stalls[(name, inc)] = (tick, f.loop_stall_ticks)
        return f.loop_stall_ticks

    def sense(
        self, plan: RobotPlan, state: WorldState, incs: Mapping[str, int], obs: dict[str, Observation]
    ) -> tuple[dict[str, Observation], list[Event]]:
        """Every target's observation through its faulty sensors, and the faults not told yet."""
        out: dict[str, Observation] = {}
        told: list[Event] = []
        for name, o in obs.items():
            out[name], faults = sense_faults(plan, self.seed, state, incs[name], o)
            k = self._loop_stall(plan.of(name, o.tick), name, incs[name], o.tick)
            if k:
                out[name] = structs.replace(out[name], stall=k)
                faults.append(_fault(o.tick, name, "loop_stall", x=k))
            if (name, o.tick) not in self._sensed:  # a resend repeats the same observation: tell its faults once
                self._sensed.add((name, o.tick))
                told.extend(faults)
        if obs:
            t = next(iter(obs.values())).tick
            self._sensed = {k for k in self._sensed if k[1] >= t - 1}  # only a tick's resends ask again
        return out, told

    def act(
        self, plan: RobotPlan, state: WorldState, actions: Mapping[str, Act], incs: Mapping[str, int]
    ) -> tuple[dict[str, Act], list[Event]]:
        return act_faults(plan, self.seed, state, actions, incs)

    def drain(self, plan: RobotPlan, before: WorldState, after: WorldState, events: list[Event]) -> list[Event]:
        return drain(plan, before, after, events, self.power, self.homes)
