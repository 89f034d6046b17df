"""Round-creature-with-arm: Table 2's reaction plan, directed moves and operator commands (:move-to is in move_to)."""

from __future__ import annotations

import math

import coop_actors.behaviours.help as help
import coop_actors.behaviours.locate as locate
import coop_actors.behaviours.spacemap as spacemap
from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Task
from coop_actors.behaviours.motion import (
    bearing,
    distance,
    feel_force,
    hold_course,
)
from coop_actors.behaviours.move_to import is_stuck, move_to, relevant_ping
from coop_actors.behaviours.tunables import (
    COST_COMMAND,
    COST_PRECONDITION,
    HELP_CLEAR,
    HELP_REFUSALS,
    HOME_REACH,
    LOCATE_RETRY_EVERY,
    LOCATE_RETRY_MAX,
    RELOCATE_EVERY,
    RETRIEVE_SPEED,
    RIM_MARGIN,
    STUCK_DISTANCE,
    USURP_TICKS,
)
from protocol.messages import ArmCommand, MoveTo, Ping, Retrieve, Sleep, Wakeup

__all__ = ["apply_outcomes", "handle_commands", "is_stuck", "move_to", "relevant_ping", "step"]


# ---------------------------------------------------------------- commands


def handle_commands(ctx: Ctx) -> None:
    """Operator commands: sleep and wake for anyone; retrieve and move for awake retrievers."""
    for cmd in ctx.obs.commands:
        ctx.charge(COST_COMMAND)
        if isinstance(cmd, Sleep):
            ctx.update(asleep=True, claim=None)
        elif isinstance(cmd, Wakeup):
            ctx.update(asleep=False)
        elif isinstance(cmd, Retrieve | MoveTo):
            if ctx.p.kind != "retriever":
                ctx.event("command_ignored", reason="not_a_retriever")
            elif ctx.mem.asleep:
                ctx.event("command_ignored", reason="asleep")
            else:
                _start(ctx, cmd)


def _start(ctx: Ctx, cmd: Retrieve | MoveTo) -> None:
    task = ctx.mem.task
    if task is not None:
        # The world's task book marks a replaced operator task "superseded" itself; an event here would land
        # on the new task. A help is not in the book, so it is closed out loud.
        help.end_task(ctx, "help_done" if task.kind == "help" else None, reason="preempted")
    if isinstance(cmd, Retrieve):
        task = Task(kind="retrieve", started=ctx.now, old=ctx.xy, object=cmd.object)
        ctx.event("task_started", object=cmd.object, reason="retrieve")
    else:
        goal = (cmd.x, cmd.y)
        task = Task(kind="move", started=ctx.now, old=ctx.xy, target=goal, goal=goal, phase="out")
        ctx.event("task_started", x=cmd.x, y=cmd.y, reason="move")
    ctx.update(task=task, claim=None, marks=[], marks_target=None, help_requests=0)


# ---------------------------------------------------------------- locate outcomes


def apply_outcomes(ctx: Ctx) -> None:
    """Take this tick's answers to the task's own locate requests."""
    for out in ctx.outcomes:
        task = ctx.mem.task
        if task is None or out.key != task.locate_key:
            continue
        ctx.set_task(locate_key=-1)
        if out.found:
            ctx.event("located", object=out.object, by=out.by, hops=out.hops, x=out.x, y=out.y)
            if task.owner is not None and not task.grasped and distance((out.x, out.y), task.old) <= HOME_REACH:
                # An adopted retrieval whose object already lies at home: its carrier delivered it, and the
                # notes saying so were lost. Nothing is left to do.
                help.end_task(
                    ctx, "task_yielded", announce=False, other=task.owner, by=task.owner, reason="already_home"
                )
                continue
            ctx.set_task(
                object=task.object if task.object is not None else out.object, located_tick=ctx.now, locate_fails=0
            )
            if not task.grasped:  # an answer that arrives after the grasp must not redirect the trip home
                target = (out.x, out.y)
                moved = task.target is not None and distance(task.target, target) > STUCK_DISTANCE
                ctx.set_task(target=target, usurped_until=-1 if moved else task.usurped_until, held=out.held)
            continue
        ctx.event("locate_failed", object=task.object, reason=out.reason)
        # Only a failure while the place is unknown (or was just contradicted by a refused grasp) counts:
        # a failed re-locate of a target still believed in place leaves the trip going.
        counts = task.target is None or task.usurped_until >= ctx.now
        if task.kind == "help" and task.object is None:
            # The helper cannot tell what the obstacle is: say so and go idle.
            help.end_task(ctx, "help_done", reason="not_identified")
        else:
            # The paper's plan never gives up: a target nobody sees (removed, hidden, out of every
            # beacon's range) is asked for again, less and less often, until the operator or
            # max_ticks ends the task; each failure is in the trace with its reason.
            # An obstructed view is asked again at the plain interval: things move, and it may clear.
            fails = task.locate_fails + int(counts)
            backoff = counts and not out.reason.startswith("obstructed")
            wait = min(LOCATE_RETRY_MAX, LOCATE_RETRY_EVERY << min(fails, 8)) if backoff else LOCATE_RETRY_EVERY
            ctx.set_task(locate_fails=fails, next_locate=ctx.now + wait)


def _want_locate(ctx: Ctx, task: Task) -> None:
    """:locate target-object when it is unknown, stale (it may move), or after a refused grasp."""
    if task.locate_key >= 0 or task.object is None or task.grasped or ctx.now < task.next_locate:
        return
    if task.target is not None and ctx.now - task.located_tick < RELOCATE_EVERY and task.usurped_until < ctx.now:
        return
    key = locate.start_own(ctx, object=task.object)
    ctx.set_task(locate_key=key, next_locate=ctx.now + RELOCATE_EVERY // 2)


# ---------------------------------------------------------------- Table 2 and directed moves


def _check(ctx: Ctx, ping: Ping | None) -> bool:
    """Evaluate one Table 2 precondition if the budget affords it; else degrade the tick (survival first)."""
    if ctx.affords(COST_PRECONDITION, ctx.send_reserve):
        ctx.charge(COST_PRECONDITION)
        return True
    hold_course(ctx, ping)
    return False


def _stay_out_of_trouble(ctx: Ctx, ping: Ping | None) -> None:
    if feel_force(ctx, ping) and ctx.plan == "idle":
        ctx.plan = "runaway"


def _observe_grasp(ctx: Ctx, task: Task) -> Task:
    """target-object-grasped as the world reports it; a refused grasp means the object is usurped (or gone)."""
    grasped = task.object is not None and ctx.obs.holding == task.object
    changes: dict[str, object] = {"grasped": grasped}
    if task.grasped and not grasped:
        # Lost it on the way home (the tow slipped off, or it was taken): it lies where the arm let go of it,
        # which the carrier knows without a beacon. Go back for it there; a refused grasp locates it anew.
        off = task.tow_offset
        at = None if off is None else (ctx.obs.x + off[0], ctx.obs.y + off[1])
        changes.update(target=at, next_locate=ctx.now, usurped_until=-1)
    elif task.grasp_tick >= 0 and not grasped:
        changes.update(
            usurped_until=ctx.now + USURP_TICKS, next_locate=ctx.now, grasp_tick=-1, refusals=task.refusals + 1
        )
    elif grasped:
        changes.update(grasp_tick=-1)
        if not task.grasped and task.target is not None:
            # A tow moves with its holder: where it is now is where it was located, as seen from here then.
            changes.update(tow_offset=(task.target[0] - ctx.obs.x, task.target[1] - ctx.obs.y))
    ctx.set_task(**changes)
    return ctx.mem.task or task


def _retrieve(ctx: Ctx, task: Task, ping: Ping | None) -> None:
    task = _observe_grasp(ctx, task)
    if task.kind == "help" and (task.refusals >= HELP_REFUSALS or task.held):
        # A retriever chases a usurped target until it is released; a helper must not keep its requester
        # waiting: an obstacle in someone's arm is that creature's tow, and it moves.
        ctx.plan = "idle"
        help.end_task(ctx, "help_done", reason="usurped")
        _stay_out_of_trouble(ctx, ping)
        return
    if not _check(ctx, ping):
        return
    # A helper is done only after turning for its clear home (row 3 sets it, and sends its done): grasping
    # the obstacle from where it heard the request would otherwise let it go where it stood.
    turned = task.kind != "help" or task.target == task.old
    if task.grasped and turned and distance(ctx.xy, task.old) < RETRIEVE_SPEED:
        ctx.plan = "done"
        if task.kind == "help":
            help.end_task(ctx, "help_done", notify=False)
        else:
            help.end_task(ctx, "task_done", reason="retrieve")
        ctx.arm = ArmCommand(extend=False, release=True)
        return
    if not _check(ctx, ping):
        return
    if task.grasped and task.target == task.old:
        ctx.plan = "heading-home"
        move_to(ctx, task.old, ping)
        return
    if not _check(ctx, ping):
        return
    if task.grasped:
        ctx.plan = "turning-for-home"
        home = _clear_home(ctx, task) if task.kind == "help" else task.old
        ctx.set_task(target=home, old=home)
        if task.kind == "help":
            help.send_done(ctx, success=True)
        _stay_out_of_trouble(ctx, ping)
        return
    if not _check(ctx, ping):
        return
    usurped = task.held or ctx.now < task.usurped_until  # seen in an arm, or a grasp was just refused
    if task.target is not None and distance(ctx.xy, task.target) <= ctx.p.arm_length and not usurped:
        ctx.plan = "grab-object"
        ctx.arm = ArmCommand(extend=True, direction=bearing(ctx.xy, task.target), grasp=task.object)
        ctx.set_task(grasp_tick=ctx.now)
        _stay_out_of_trouble(ctx, ping)
        return
    if not _check(ctx, ping):
        return
    if task.object is not None:
        ctx.plan = "still-trying"
        _want_locate(ctx, task)
        task = ctx.mem.task or task
        if task.target is None or distance(ctx.xy, task.target) <= ctx.p.arm_length:
            _stay_out_of_trouble(ctx, ping)  # nowhere to go yet, or waiting for a usurped object
        else:
            move_to(ctx, task.target, ping)
        return
    ctx.plan = "identifying"  # a helper waiting to learn what the obstacle is
    if task.locate_key < 0:
        # Its identify request was dropped to fit the state budget, and the obstacle's point with it.
        help.end_task(ctx, "help_done", reason="state_budget")
    _stay_out_of_trouble(ctx, ping)


def _clear_home(ctx: Ctx, task: Task) -> tuple[int, int]:
    """Where a helper tows the obstacle: home, if that pulls it HELP_CLEAR away; else a point that does.

    A tow moves with its holder, so the obstacle travels exactly as far as the helper does from where it
    grasped it. The paper's helper returns to where it heard the request; one that heard it near the
    obstacle would let go after a few steps and leave the way blocked (measured in fair-fault runs). So it
    goes at least HELP_CLEAR (and the RETRIEVE_SPEED it may stop short) from here, away from the spot through
    where it stands, turning as little as it must to keep both itself and its tow inside the work area.
    """
    spot = task.target or task.help_at  # where the obstacle stood when grasped (else where it was said to be)
    here = ctx.xy
    off = task.tow_offset or (0, 0)
    reach = HELP_CLEAR + RETRIEVE_SPEED
    if spot is None or (distance(task.old, here) >= reach and _inside(ctx, task.old, off)):
        return task.old
    away = bearing(spot, here) if distance(here, spot) >= 1.0 else bearing(here, task.old)
    homes = []
    for turn in (0, 30, -30, 60, -60, 90, -90, 120, -120, 150, -150, 180):
        a = math.radians(away + turn)
        home = (round(here[0] + reach * math.cos(a)), round(here[1] + reach * math.sin(a)))
        if _inside(ctx, home, off):
            return home
        homes.append(home)
    return homes[0]  # a work area too small for any: the first choice, and the world's rim stops it


def _inside(ctx: Ctx, home: tuple[int, int], off: tuple[int, int]) -> bool:
    """The helper at home, and its tow beside it, both clear of the work area's rim (unknown: no rim)."""
    area = ctx.p.area
    if area <= 0:
        return True
    margin = ctx.p.radius + RIM_MARGIN
    tow = (home[0] + off[0], home[1] + off[1])
    return math.hypot(*home) + margin <= area and math.hypot(*tow) + margin <= area


def _directed_move(ctx: Ctx, task: Task, ping: Ping | None) -> None:
    if not _check(ctx, ping):
        return
    if task.phase == "out" and task.goal is not None:
        if distance(ctx.xy, task.goal) < RETRIEVE_SPEED:
            ctx.plan = "arrived"
            ctx.event("arrived", x=task.goal[0], y=task.goal[1])
            ctx.set_task(phase="home", target=task.old)
            _stay_out_of_trouble(ctx, ping)
            return
        ctx.plan = "move-out"
        move_to(ctx, task.goal, ping)
        return
    if not _check(ctx, ping):
        return
    if distance(ctx.xy, task.old) < RETRIEVE_SPEED:
        ctx.plan = "done"
        help.end_task(ctx, "task_done", reason="move")
        return
    ctx.plan = "move-home"
    move_to(ctx, task.old, ping)


def step(ctx: Ctx) -> None:
    """One pass of the retriever's control loop (after the radio and the locate chain were handled).

    Sensing and survival always run; each Table 2 precondition is checked against the ops budget first.
    """
    apply_outcomes(ctx)
    if ctx.p.navigation == "map":
        spacemap.feed_ring(ctx)  # the map first: the plan below follows it
    ping = relevant_ping(ctx)
    task = ctx.mem.task
    if task is None:
        if _check(ctx, ping):
            ctx.plan = "idle"  # row 6: no target-object, stay out of trouble
            if ctx.obs.holding is not None and ctx.arm is None:
                # No target-object, yet something in the arm: a release the world never carried out (an act
                # that came late, after a stalled loop). Row 6 keeps nothing in tow, so it lets go again.
                ctx.arm = ArmCommand(extend=False, release=True)
            _stay_out_of_trouble(ctx, ping)
    elif task.kind == "move":
        _directed_move(ctx, task, ping)
    else:
        _retrieve(ctx, task, ping)
