"""Task bookkeeping: which operator task each creature has and how it ended (pure)."""

from __future__ import annotations

from dataclasses import dataclass, field

from protocol.messages import Event, TaskResult

__all__ = ["TaskBook"]

_ENDED = frozenset({"done", "failed", "ignored", "killed"})


@dataclass(slots=True)
class _Task:
    creature: str
    kind: str
    target: str
    start: int
    status: str = "pending"
    end: int = 0
    reason: str = ""


@dataclass(slots=True)
class TaskBook:
    """Every task given in a run, updated from the creatures' events."""

    tasks: list[_Task] = field(default_factory=list)

    def add(self, creature: str, kind: str, target: str, tick: int) -> None:
        # A new task replaces what the creature was doing, as in the paper's reaction plan.
        for t in self.tasks:
            if t.creature == creature and t.status == "pending":
                t.status, t.end, t.reason = "failed", tick, "superseded"
        self.tasks.append(_Task(creature, kind, target, tick))

    def _current(self, creature: str) -> _Task | None:
        for t in reversed(self.tasks):
            if t.creature == creature and t.status == "pending":
                return t
        return None

    def on_event(self, ev: Event) -> None:
        task = self._current(ev.creature)
        if task is None:
            return
        if ev.kind == "task_done":
            task.status, task.end = "done", ev.tick
        elif ev.kind == "task_failed":
            task.status, task.end, task.reason = "failed", ev.tick, ev.reason or "unknown"
        elif ev.kind == "command_ignored":
            task.status, task.end, task.reason = "ignored", ev.tick, ev.reason or "asleep"

    def on_killed(self, creature: str, tick: int) -> None:
        task = self._current(creature)
        if task is not None:
            task.status, task.end, task.reason = "killed", tick, "killed"

    @property
    def all_ended(self) -> bool:
        return bool(self.tasks) and all(t.status in _ENDED for t in self.tasks)

    def results(self, last_tick: int) -> list[TaskResult]:
        out = []
        for t in self.tasks:
            status, reason, end = t.status, t.reason, t.end
            if status == "pending":
                status, reason, end = "failed", "out_of_ticks", last_tick
            out.append(TaskResult(t.creature, t.kind, t.target, status, max(0, end - t.start), reason))
        return out
