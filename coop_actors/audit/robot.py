"""Checkers of the world's own truth: robot-fault decisions, vision answers, tows, late acts and batteries.

Each reads the frames, the observations and the acts, and recomputes what it checks from the seed and the
geometry; it imports none of the constants it checks from the code that applies them. Frames hold whole
units, so geometric tests allow ROUNDING of slack.
"""

from __future__ import annotations

import math
from collections import Counter

from coop_actors.audit.transcript import Transcript
from coop_actors.audit.world import object_of
from protocol.messages import BodyPose, Event, Observation, WorldFrame
from protocol.robot import RobotFaults, robot_draw, robot_gauss
from protocol.summary import Finding
from world_service.geometry import Footprint, object_footprint, penetration

__all__ = ["check_late_acts", "check_power", "check_robot_ledger", "check_tow", "faults_told", "pose_in"]

ROUNDING = 1.5  # frames hold whole units: this much slack per pose
CUT = 2 * ROUNDING  # how deep a body or a tow may seem to cut into an object, both rounded in the frame


def faults_told(tr: Transcript) -> dict[tuple[str, int], list[Event]]:
    """(creature, tick) -> the robot faults the world told for it."""
    out: dict[tuple[str, int], list[Event]] = {}
    for t in sorted(tr.frames):
        for ev in tr.frames[t].events:
            if ev.kind == "robot_fault":
                out.setdefault((ev.creature, ev.tick), []).append(ev)
    return out


def _inc(tr: Transcript, name: str, tick: int) -> int | None:
    act = tr.acts.get(tick, {}).get(name)
    return None if act is None else act.inc


def _draw_says(f: RobotFaults, seed: int, ev: Event, inc: int) -> str:
    """Why the seed disagrees with a told fault ('' when it agrees)."""
    kind, name, t, i = ev.reason or "", ev.creature, ev.tick, ev.hops or 0
    rates = {
        "sonar_miss": f.sonar_miss,
        "sonar_phantom": f.sonar_phantom,
        "vision_fail": f.vision_fail,
        "vision_misread": f.vision_misread,
        "slip": f.slip,
        "stall": f.stall,
        "grasp_fail": f.grasp_fail,
        "tow_slip": f.tow_slip,
        "loop_stall": f.loop_stall,
    }
    if kind in rates:
        u = robot_draw(seed, name, inc, t, kind, i)
        return "" if u < rates[kind] else f"the draw {u:.3f} is not under {kind}={rates[kind]:g}"
    if kind == "sonar_noise":
        want = round(f.sonar_noise * robot_gauss(seed, name, inc, t, "sonar_noise"))
        return "" if want == ev.x else f"the seed gives noise {want}, not {ev.x}"
    if kind == "drift":
        err = f.drift * robot_gauss(seed, name, inc, t, "drift")
        return "" if ev.x is not None and abs(err - ev.x) <= 1 else f"the seed gives drift {err:.1f}, not {ev.x}"
    if kind == "vision_range":
        return "" if f.vision_bias or f.vision_noise else "no ranging error is set"
    if kind in ("flat", "recharged"):
        return "" if f.battery else "no battery is set"
    return f"{kind!r} is not a robot fault"


def pose_in(f: WorldFrame | None, name: str) -> BodyPose | None:
    if f is None:
        return None
    return next((b for b in f.bodies if b.name == name), None)


def check_robot_ledger(tr: Transcript) -> list[Finding]:
    """robot ledger: every robot fault the world told is the seed's decision, and every one the seed makes is told."""
    out: list[Finding] = []
    plan, seed = tr.plan.robot, tr.seed
    told = faults_told(tr)
    for (name, t), evs in sorted(told.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        inc = _inc(tr, name, t)
        for ev in evs:
            why = _draw_says(plan.of(name, t), seed, ev, inc or 1) if inc is not None else ""
            if why:
                out.append(Finding("robot_ledger", t, f"{name}'s {ev.reason} at {t}: {why}", [name]))
    if plan.is_empty:
        return out
    for t in sorted(tr.acts):
        applied = tr.frames[t].acted if t in tr.frames else {}
        for name, act in sorted(tr.acts[t].items()):
            if name not in applied:
                continue  # a late act: the world took its events, not its motion or arm
            f = plan.of(name, t)
            kinds = {e.reason for e in told.get((name, t), [])}
            before = pose_in(tr.frames.get(t - 1), name)
            holding = before.holding if before is not None else None
            want: list[str] = []
            stalled = f.stall and any(
                s >= 1 and robot_draw(seed, name, act.inc, s, "stall") < f.stall
                for s in range(t - f.stall_ticks + 1, t + 1)
            )
            if act.speed > 0 and not stalled and f.slip and robot_draw(seed, name, act.inc, t, "slip") < f.slip:
                want.append("slip")
            arm = act.arm
            if arm is not None and arm.grasp is not None and arm.grasp != holding and f.grasp_fail:
                tow = holding is not None and f.tow_slip and robot_draw(seed, name, act.inc, t, "tow_slip") < f.tow_slip
                if not tow and robot_draw(seed, name, act.inc, t, "grasp_fail") < f.grasp_fail:
                    want.append("grasp_fail")
            if f.stall and robot_draw(seed, name, act.inc, t, "stall") < f.stall:
                want.append("stall")
            if (
                act.speed > 0
                and not stalled
                and f.drift
                and round(f.drift * robot_gauss(seed, name, act.inc, t, "drift"))
            ):
                want.append("drift")
            o = tr.obs.get((name, t))
            if o is not None:
                want += _sense_wanted(f, seed, name, act.inc, t, o, kinds)
            for kind in want:
                if kind not in kinds:
                    out.append(
                        Finding(
                            "robot_ledger", t, f"the seed makes {name}'s {kind} at {t}; the world told none", [name]
                        )
                    )
    out.extend(_loop_stalls_untold(tr, told))
    return out


def _inc_at(tr: Transcript, name: str, tick: int) -> int:
    """The creature's incarnation at a tick, from its restarts."""
    return max((inc for (n, inc), t in tr.restarts.items() if n == name and t <= tick), default=1)


def _loop_stalls_untold(tr: Transcript, told: dict[tuple[str, int], list[Event]]) -> list[Finding]:
    """Every loop stall the seed draws (a loop already stalled draws none) must be told at its tick."""
    out: list[Finding] = []
    plan, seed = tr.plan.robot, tr.seed
    stall: dict[tuple[str, int], tuple[int, int]] = {}  # (creature, inc) -> its last stall (tick, k)
    for name, t in sorted(tr.obs, key=lambda k: (k[1], k[0])):
        f = plan.of(name, t)
        if not f.loop_stall:
            continue
        inc = _inc_at(tr, name, t)
        began = stall.get((name, inc))
        if began is not None and began[0] <= t < began[0] + began[1]:
            continue
        if robot_draw(seed, name, inc, t, "loop_stall") < f.loop_stall:
            stall[(name, inc)] = (t, f.loop_stall_ticks)
            if not any(e.reason == "loop_stall" for e in told.get((name, t), [])):
                what = f"the seed stalls {name}'s loop at {t}; the world told none"
                out.append(Finding("robot_ledger", t, what, [name]))
    return out


def _sense_wanted(
    f: RobotFaults, seed: int, name: str, inc: int, t: int, o: Observation, told: set[str | None]
) -> list[str]:
    """The sensor faults the seed makes on what the creature was given (each must have been told)."""
    want = []
    missed = f.sonar_miss and robot_draw(seed, name, inc, t, "sonar_miss") < f.sonar_miss
    if o.proximity is not None and "sonar_phantom" not in told:
        if missed:
            want.append("sonar_miss")  # a reading got through that the seed drops (a phantom comes only with none)
        elif f.sonar_noise and round(f.sonar_noise * robot_gauss(seed, name, inc, t, "sonar_noise")):
            want.append("sonar_noise")
    for i in range(len(o.vision)):
        if f.vision_fail and robot_draw(seed, name, inc, t, "vision_fail", i) < f.vision_fail:
            want.append("vision_fail")
    return want


# ---------------------------------------------------------------- tows, late acts, batteries


def check_tow(tr: Transcript) -> list[Finding]:
    """tow: a towed object moves with its one holder, and neither a body nor a tow cuts into an obstacle."""
    out: list[Finding] = []
    cut: set[tuple[str, str]] = set()  # one finding per pair: its first tick says it
    for t in sorted(tr.frames):
        f, before = tr.frames[t], tr.frames.get(t - 1)
        if before is None:
            continue
        objs0 = {p.name: p for p in before.objects}
        objs1 = {p.name: p for p in f.objects}
        bodies0 = {b.name: b for b in before.bodies}
        holders: Counter[str] = Counter(b.holding for b in f.bodies if b.holding is not None)
        for b in f.bodies:
            h = b.holding
            b0 = bodies0.get(b.name)
            if h is None or b0 is None or b0.holding != h or holders[h] != 1 or h not in objs0 or h not in objs1:
                continue
            dbx, dby = b.x - b0.x, b.y - b0.y
            dox, doy = objs1[h].x - objs0[h].x, objs1[h].y - objs0[h].y
            if math.hypot(dbx - dox, dby - doy) > 2 * ROUNDING + 1:
                out.append(
                    Finding(
                        "tow", t, f"{h} moved ({dox}, {doy}) while its holder {b.name} moved ({dbx}, {dby})", [b.name]
                    )
                )
        out.extend(_cuts(t, f, cut))
    return out


def _cuts(t: int, f: WorldFrame, reported: set[tuple[str, str]]) -> list[Finding]:
    """Bodies and towed objects that cut deeper than CUT into an object (the objects checker covers the rest)."""
    out: list[Finding] = []
    feet = {p.name: object_footprint(object_of(p)) for p in f.objects}
    towed = {p.name: p.held_by for p in f.objects if p.held_by is not None}
    movers = [(b.name, Footprint(b.x, b.y, b.radius), b.holding, b.name) for b in f.bodies if b.alive]
    movers += [(name, feet[name], name, holder) for name, holder in towed.items()]
    for name, fp, own, who in movers:
        for other, ofp in feet.items():
            if other == own or (name, other) in reported or math.hypot(fp.x - ofp.x, fp.y - ofp.y) >= fp.r + ofp.r:
                continue
            if other in towed and name in towed:
                continue  # two tows: the objects checker's overlap
            depth = penetration(fp, ofp)
            if depth > CUT:
                reported.add((name, other))
                what = name if name == who else f"{name} towed by {who}"
                out.append(Finding("tow", t, f"{what} cuts {depth:.1f} into {other}", [who]))
    return out


def check_late_acts(tr: Transcript) -> list[Finding]:
    """late acts: the world applies an act only at its own tick, and takes a late act's events at most once."""
    out: list[Finding] = []
    seen: Counter[tuple[str, int]] = Counter()
    events: Counter[bytes] = Counter()
    import msgspec

    late = {(e.creature, e.tick) for f in tr.frames.values() for e in f.events if e.kind == "late_act"}
    gone = {e.creature: e.tick for f in tr.frames.values() for e in f.events if e.kind in ("killed", "died")}
    stalls: dict[str, tuple[int, int]] = {}  # creature -> the loop stall in force (tick, k)
    for t in sorted(tr.frames):
        f = tr.frames[t]
        for name, tick in sorted(f.acted.items()):
            if tick != t:
                out.append(Finding("late_acts", t, f"{name}'s act of tick {tick} was applied at tick {t}", [name]))
            s0 = stalls.get(name)
            if s0 is not None and s0[0] <= t < s0[0] + s0[1]:
                out.append(
                    Finding("late_acts", t, f"{name}'s loop stalled at {s0[0]}, yet an act was applied at {t}", [name])
                )
        for ev in f.events:
            if ev.kind == "robot_fault" and ev.reason == "loop_stall" and ev.x:
                stalls[ev.creature] = (ev.tick, ev.x)
                due = ev.tick + ev.x
                ended = due > tr.last_tick or gone.get(ev.creature, 10**9) <= due
                if (ev.creature, ev.tick) not in late and not ended:
                    out.append(
                        Finding(
                            "late_acts",
                            t,
                            f"{ev.creature}'s act held by its stall at {ev.tick} never came late",
                            [ev.creature],
                        )
                    )
        for ev in f.events:
            if ev.kind == "late_act":
                key = (ev.creature, ev.tick)
                seen[key] += 1
                if seen[key] == 2:
                    out.append(
                        Finding(
                            "late_acts", t, f"{ev.creature}'s late act of tick {ev.tick} was taken twice", [ev.creature]
                        )
                    )
            elif ev.kind in ("task_started", "task_done", "help_requested", "located", "stuck"):
                key_b = msgspec.json.encode(ev)
                events[key_b] += 1
                if events[key_b] == 2:
                    out.append(
                        Finding(
                            "late_acts", t, f"{ev.creature}'s {ev.kind} of tick {ev.tick} was told twice", [ev.creature]
                        )
                    )
    return out


def check_power(tr: Transcript) -> list[Finding]:
    """power: a battery runs flat when travel and grasps have used its charge, not before or after; then it stops."""
    out: list[Finding] = []
    plan = tr.plan.robot
    if plan.is_empty:
        return out
    used: dict[str, float] = {}
    flat: dict[str, int] = {}
    for t in sorted(tr.frames):
        f, before = tr.frames[t], tr.frames.get(t - 1)
        if before is None:
            continue
        b0s = {b.name: b for b in before.bodies}
        grasps = {e.creature for e in f.events if e.kind == "grasped"}
        for b in f.bodies:
            rf = plan.of(b.name, t)
            b0 = b0s.get(b.name)
            if not rf.battery or b0 is None or not b0.alive:
                continue
            step = math.hypot(b.x - b0.x, b.y - b0.y) * (2.0 if b.holding is not None else 1.0)
            used[b.name] = used.get(b.name, 0.0) + step + (rf.arm_cost if b.name in grasps else 0.0)
            if b.name in flat and step > 2 * ROUNDING:
                out.append(
                    Finding("power", t, f"{b.name} moved {step:.0f} after running flat at {flat[b.name]}", [b.name])
                )
            slack = 0.1 * rf.battery + 10 * ROUNDING
            if b.name not in flat and not rf.recharge and used[b.name] > rf.battery + slack:
                flat[b.name] = t
                out.append(
                    Finding(
                        "power",
                        t,
                        f"{b.name} used {used[b.name]:.0f} of a {rf.battery:g} battery and is not flat",
                        [b.name],
                    )
                )
        for ev in f.events:
            if ev.kind == "robot_fault" and ev.reason == "flat":
                rf = plan.of(ev.creature, t)
                if not rf.recharge and used.get(ev.creature, 0.0) < rf.battery - 0.1 * rf.battery - 10 * ROUNDING:
                    out.append(
                        Finding(
                            "power",
                            t,
                            f"{ev.creature} ran flat after using {used.get(ev.creature, 0.0):.0f} of {rf.battery:g}",
                            [ev.creature],
                        )
                    )
                flat.setdefault(ev.creature, t)
            if ev.kind == "robot_fault" and ev.reason == "recharged":
                flat.pop(ev.creature, None)
                used[ev.creature] = 0.0
    return out
