"""Task handover: "losing a retriever-bot will only burden another retriever with more tasks to do of the same type".

Through the radio alone. A retriever carrying an operator task says so every NOTE_EVERY ticks (a
TaskNote naming the task by its owner and the tick it was given) and once more, three times over, when it
ends. Every retriever keeps what it heard; an idle one that hears nothing of a task for NOTE_SILENCE ticks
takes it on, bringing the object (or making the move) to the owner's home, and says so in notes of its own.
Two carriers of one task (a false suspicion, or two adopters at once) settle it as help does, with one
winner: the owner keeps its task, and between adopters the lower name does; the other yields, letting go
of anything it holds.
"""

from __future__ import annotations

import msgspec

from coop_actors.behaviours.context import Ctx
from coop_actors.behaviours.memory import Task, Watch
from coop_actors.behaviours.tunables import COST_ITEM, COST_PRECONDITION, NOTE_EVERY, NOTE_SILENCE, WATCH_MAX
from protocol.messages import TaskNote

__all__ = ["carried", "ended", "maintain", "on_note"]

OPERATOR = ("retrieve", "move")
DONE_REPEATS = 3
FIRST_NOTES = 3
ENDED_MAX = 8


def carried(ctx: Ctx, task: Task) -> tuple[str, int]:
    """The name of a task this creature carries: its owner and the tick the operator gave it."""
    return (task.owner or ctx.me, task.given if task.given >= 0 else task.started)


def _object_at(ctx: Ctx, task: Task) -> tuple[int, int] | None:
    """Where the task's object is, as this carrier knows it: in its arm, or where it is headed for it."""
    if task.kind != "retrieve":
        return None
    if not task.grasped or task.tow_offset is None:
        return None if task.grasped else task.target
    return (ctx.obs.x + task.tow_offset[0], ctx.obs.y + task.tow_offset[1])


def _note(ctx: Ctx, task: Task, done: bool = False) -> None:
    owner, given = carried(ctx, task)
    home, goal = task.old, task.goal or (0, 0)
    at = None if done else _object_at(ctx, task)
    ctx.send(
        TaskNote,
        task=task.kind,
        owner=owner,
        given=given,
        object=task.object,
        home_x=home[0],
        home_y=home[1],
        goal_x=goal[0],
        goal_y=goal[1],
        done=done,
        at_x=None if at is None else at[0],
        at_y=None if at is None else at[1],
    )


def ended(ctx: Ctx, task: Task) -> None:
    """An operator task ended here (done, superseded or given up): say so now and on the next ticks."""
    if task.kind not in OPERATOR:
        return
    owner, given = carried(ctx, task)
    _note(ctx, task, done=True)
    _say_done(ctx, owner, given, task.kind, DONE_REPEATS - 1)
    ended = [k for k in ctx.mem.ended if k != (owner, given)] + [(owner, given)]
    ctx.update(ended=ended[-ENDED_MAX:], note_tick=ctx.now)


def _say_done(ctx: Ctx, owner: str, given: int, kind: str, times: int) -> None:
    pending = [d for d in ctx.mem.done_notes if d[:2] != (owner, given)]
    ctx.update(done_notes=(pending + [(owner, given, kind)] * times)[-8:])


def on_note(ctx: Ctx, msg: TaskNote) -> bool:
    """Hear a peer's note: remember its task, forget an ended one; True when this creature must yield its own."""
    ctx.charge(COST_PRECONDITION)
    key = (msg.owner, msg.given)
    # A note of an owner's newer task supersedes its older ones: the operator's latest command stands.
    watch = [w for w in ctx.mem.watch if w.owner != msg.owner or w.given > msg.given]
    ctx.charge(COST_ITEM * len(ctx.mem.watch))
    task = ctx.mem.task
    if task is not None and task.kind in OPERATOR and task.owner == msg.owner and carried(ctx, task)[1] < msg.given:
        ctx.update(watch=watch[-WATCH_MAX:])
        return True  # carried here for an owner the operator has since given another task: it is superseded
    if task is not None and task.kind in OPERATOR and carried(ctx, task) == key:
        # Done elsewhere (an adopter hears so), or another keeps it: this creature lets go. The owner keeps its own.
        yields = (msg.done and task.owner is not None) or not _keeps(ctx.me, task, msg.sender)
        if yields and not msg.done:
            watch.append(_watch(ctx, msg))  # the carrier it yields to may die too: watch it as any other
        ctx.update(watch=watch[-WATCH_MAX:])
        return yields
    if key in ctx.mem.ended:
        if not msg.done:
            _say_done(ctx, msg.owner, msg.given, msg.task, 1)  # a carrier that missed the end: tell it again
        ctx.update(watch=watch)
        return False
    if not msg.done:
        watch.append(_watch(ctx, msg))
    ctx.update(watch=watch[-WATCH_MAX:])
    return False


def _watch(ctx: Ctx, msg: TaskNote) -> Watch:
    """What a note tells of a task carried elsewhere, heard now."""
    home, goal = (msg.home_x, msg.home_y), (msg.goal_x, msg.goal_y)
    at = (msg.at_x, msg.at_y) if msg.at_x is not None and msg.at_y is not None else None
    return Watch(msg.owner, msg.given, msg.sender, msg.task, msg.object, home, goal, ctx.now, at)


def _keeps(me: str, task: Task, other: str) -> bool:
    """Whether this carrier keeps a task another also carries: the owner does, else the lower name."""
    if task.owner is None:
        return True  # the operator gave it to this creature
    if other == task.owner:
        return False
    return me < other


def maintain(ctx: Ctx) -> None:
    """Stage 3: the carried task's heartbeat, repeated done notes, and taking on a task gone silent."""
    task = ctx.mem.task
    if ctx.mem.done_notes and ctx.affords(COST_PRECONDITION, ctx.send_reserve):
        owner, given, kind = ctx.mem.done_notes[0]
        ctx.update(done_notes=ctx.mem.done_notes[1:])
        ctx.send(TaskNote, task=kind, owner=owner, given=given, done=True)
    if task is not None and task.kind in OPERATOR:
        # The first notes of a task go out on three ticks running: a peer that missed them all never learns of it.
        # A tow moves every tick, and a carrier that dies drops it where it is: while towing, say where each tick.
        early = ctx.now - task.started < FIRST_NOTES or task.grasped
        if early or ctx.now - ctx.mem.note_tick >= NOTE_EVERY or ctx.now < ctx.mem.note_tick:
            _note(ctx, task)
            ctx.update(note_tick=ctx.now)
        return
    if task is not None or ctx.mem.asleep or ctx.mem.claim is not None or ctx.mem.rescue is not None:
        return
    silent = [w for w in ctx.mem.watch if ctx.now - w.heard > NOTE_SILENCE]
    if not silent or not ctx.affords(COST_PRECONDITION, ctx.behaviour_reserve):
        return
    ctx.charge(COST_PRECONDITION)
    w = min(silent, key=lambda w: (w.given, w.owner))
    _adopt(ctx, w)


def _adopt(ctx: Ctx, w: Watch) -> None:
    if w.task == "move":
        task = Task(kind="move", started=ctx.now, old=w.home, target=w.goal, goal=w.goal, phase="out")
    else:
        # Its carrier said where the object was: go there, as if a beacon had located it (it re-locates too).
        task = Task(kind="retrieve", started=ctx.now, old=w.home, object=w.object, target=w.at, located_tick=ctx.now)
    task = msgspec.structs.replace(task, owner=w.owner, given=w.given)
    ctx.update(
        task=task,
        watch=[x for x in ctx.mem.watch if x is not w],
        marks=[],
        marks_target=None,
        help_requests=0,
    )
    home_x, home_y = w.home
    ctx.event(
        "task_adopted", object=w.object, other=w.carrier, by=w.owner, reason=f"{w.task}@{w.given}", x=home_x, y=home_y
    )
    _note(ctx, task)
    ctx.update(note_tick=ctx.now)
