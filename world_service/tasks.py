"""Task bookkeeping: which operator task each creature has and how it ended (pure)."""

from __future__ import annotations

from dataclasses import dataclass, field

from protocol.messages import Event, TaskResult

__all__ = ["TaskBook"]

_ENDED = frozenset({"done", "failed", "ignored", "killed"})
HANDOVER_GRACE = 150  # ticks a killed carrier's task stays open for a peer to carry on (the handover protocol)


@dataclass(slots=True)
class _Task:
    creature: str
    kind: str
    target: str
    start: int
    status: str = "pending"
    end: int = 0
    reason: str = ""
    carrier: str = ""  # who carries it now: the creature it was given to, or a peer that took it on
    handovers: int = 0

    def __post_init__(self) -> None:
        self.carrier = self.carrier or self.creature


def _given(ev: Event) -> int:
    """The tick a handover event's task was given at (its reason reads KIND@TICK)."""
    _, at, tick = (ev.reason or "").rpartition("@")
    return int(tick) if at and tick.isdigit() else -1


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

    def _named(self, owner: str, given: int) -> _Task | None:
        return next((t for t in self.tasks if t.creature == owner and t.start == given), None)

    def on_event(self, ev: Event) -> None:
        if ev.kind == "task_adopted":
            self._adopted(ev)
            return
        if ev.kind == "task_done" and ev.by is not None:
            # A task carried on for its owner (the event names it): done by the creature that carried it.
            named = self._named(ev.by, _given(ev))
            if named is not None and named.status in ("pending", "killed"):
                named.status, named.end, named.reason, named.carrier = "done", ev.tick, "", ev.creature
            return
        task = self._current(ev.creature)
        if task is None:
            return
        if ev.kind == "task_done":
            task.status, task.end = "done", ev.tick
        elif ev.kind == "task_failed":
            task.status, task.end, task.reason = "failed", ev.tick, ev.reason or "unknown"
        elif ev.kind == "command_ignored":
            task.status, task.end, task.reason = "ignored", ev.tick, ev.reason or "asleep"

    def _adopted(self, ev: Event) -> None:
        """A peer took on a task whose carrier fell silent: the task goes on with it (a done one stays done)."""
        task = self._named(ev.by or "", _given(ev))
        if task is None or task.status not in ("pending", "killed"):
            return
        task.status, task.end, task.reason = "pending", 0, ""
        task.carrier = ev.creature
        task.handovers += 1

    def on_killed(self, creature: str, tick: int) -> None:
        task = self._current(creature)
        if task is not None:
            task.status, task.end, task.reason = "killed", tick, "killed"

    def all_ended(self, tick: int) -> bool:
        """Every task ended; a killed carrier's only after HANDOVER_GRACE ticks in which no peer took it on."""
        return bool(self.tasks) and all(
            t.status in _ENDED and (t.status != "killed" or tick - t.end >= HANDOVER_GRACE) for t in self.tasks
        )

    def results(self, last_tick: int) -> list[TaskResult]:
        out = []
        for t in self.tasks:
            status, reason, end = t.status, t.reason, t.end
            if status == "pending":
                status, reason, end = "failed", "out_of_ticks", last_tick
            by = t.carrier if t.carrier != t.creature else None
            out.append(TaskResult(t.creature, t.kind, t.target, status, max(0, end - t.start), reason, by, t.handovers))
        return out
