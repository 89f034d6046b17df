"""What checkers and the classifier know about a run besides its summary: faults, creatures, sleeps, limits."""

from __future__ import annotations

from dataclasses import dataclass

from protocol.faults import FaultPlan, cut_by_partition
from protocol.kinds import CreatureKind
from protocol.messages import Event, TaskResult
from protocol.scenario import Scenario
from protocol.summary import RunSummary

__all__ = ["RunContext", "TaskWindow", "context_of", "cut_off_from", "task_windows"]


@dataclass(frozen=True, slots=True)
class RunContext:
    """A run's fault plan and the scenario facts the checkers need."""

    plan: FaultPlan
    max_ticks: int
    kinds: dict[str, CreatureKind]  # creature name -> kind
    radius: float = 400.0
    speed: float = 5.0  # the slowest retriever's normal speed
    sleeps: tuple[tuple[int, str, bool], ...] = ()  # (tick, creature, asleep after it), from scheduled commands

    @property
    def beacons(self) -> list[str]:
        """The creatures that can see."""
        return sorted(n for n, k in self.kinds.items() if k == "beacon")


def context_of(sc: Scenario, plan: FaultPlan | None = None, max_ticks: int | None = None) -> RunContext:
    """The context of a run of scenario sc (with plan and max_ticks overriding the scenario's own)."""
    retrievers = [c.speed for c in sc.creatures if c.kind == "retriever" and c.speed > 0]
    sleeps = tuple((c.tick, c.creature or "", c.cmd == "sleep") for c in sc.commands if c.cmd in ("sleep", "wakeup"))
    return RunContext(
        plan=plan if plan is not None else sc.faults,
        max_ticks=max_ticks if max_ticks is not None else sc.max_ticks,
        kinds={c.name: c.kind for c in sc.creatures},
        radius=sc.radius,
        speed=min(retrievers, default=5.0),
        sleeps=sleeps,
    )


@dataclass(frozen=True, slots=True)
class TaskWindow:
    """One task of the summary with the ticks it ran over."""

    index: int
    task: TaskResult
    start: int
    end: int

    @property
    def creature(self) -> str:
        return self.task.creature

    @property
    def failed(self) -> bool:
        return self.task.status != "done"


def _opens(ev: Event, task: TaskResult) -> bool:
    if ev.kind == "command_ignored":
        return True
    if ev.kind != "task_started":
        return False
    if task.kind == "move":
        return f"{ev.x},{ev.y}" == task.target
    return ev.object == task.target


def task_windows(summary: RunSummary) -> list[TaskWindow]:
    """Each task with its start (its task_started or command_ignored event) and end tick."""
    used: set[int] = set()
    out: list[TaskWindow] = []
    for i, t in enumerate(summary.tasks):
        start = 0
        for j, ev in enumerate(summary.events):
            if j not in used and ev.creature == t.creature and _opens(ev, t):
                used.add(j)
                start = ev.tick
                break
        out.append(TaskWindow(i, t, start, start + t.ticks))
    return out


def cut_off_from(ctx: RunContext, creature: str, targets: list[str], tick: int) -> bool:
    """True when no chain of two-way links joins creature to any of targets at tick (a locate needs both ways)."""
    names = list(ctx.kinds)
    parts = ctx.plan.partitions

    def linked(a: str, b: str) -> bool:
        return not cut_by_partition(parts, a, b, tick) and not cut_by_partition(parts, b, a, tick)

    seen, frontier = {creature}, [creature]
    while frontier:
        a = frontier.pop()
        for b in names:
            if b not in seen and linked(a, b):
                seen.add(b)
                frontier.append(b)
    return not any(t in seen for t in targets)
