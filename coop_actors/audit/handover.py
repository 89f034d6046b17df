"""The handover checker: an operator task outlives its carrier while a peer is free, and is done once.

Its own model, not the brain's constants: a free retriever (its plan idle) has LOST_AFTER ticks, from the
carrier's death, to be seen taking the task on; after that the task is lost. Tasks are named as the
protocol names them, by the creature the operator gave one to and the tick it was given.
"""

from __future__ import annotations

from collections import Counter

from coop_actors.audit.transcript import Transcript
from protocol.messages import Event, MoveTo, Retrieve, TaskNote
from protocol.summary import Finding

__all__ = ["LOST_AFTER", "check_handover"]

LOST_AFTER = 150  # ticks a free retriever may take to carry on a dead carrier's task (silence, then a margin)

_Key = tuple[str, int]  # the owner, the tick the operator gave it


def _tick_of(ev: Event) -> int:
    """The tick a handover event's task was given at (its reason reads KIND@TICK)."""
    _, at, tick = (ev.reason or "").rpartition("@")
    return int(tick) if at and tick.isdigit() else -1


def _events(tr: Transcript) -> list[Event]:
    return [e for t in sorted(tr.frames) for e in tr.frames[t].events]


def _given(tr: Transcript) -> list[tuple[int, str]]:
    """(tick, creature) of every operator task given, from the observations that carried the command."""
    return sorted((t, n) for (n, t), o in tr.obs.items() if any(isinstance(c, Retrieve | MoveTo) for c in o.commands))


def _told(tr: Transcript, key: _Key) -> set[str]:
    """The creatures whose brain was handed a note of this task (a peer that heard none cannot carry it on)."""
    notes = {mid for mid, m in tr.by_id().items() if isinstance(m, TaskNote) and (m.owner, m.given) == key}
    return {receiver for receiver, mid in tr.deliveries() if mid in notes}


def _idle_from(tr: Transcript, dead: str, start: int, told: set[str]) -> tuple[str, int] | None:
    """A retriever told of the task, not `dead`, whose plan was idle on every tick of LOST_AFTER ticks from start."""
    retrievers = sorted(c.name for c in tr.scenario.creatures if c.kind == "retriever" and c.name in told - {dead})
    for name in retrievers:
        run = 0
        for t in range(start, tr.last_tick + 1):
            act = tr.acts.get(t, {}).get(name)
            run = run + 1 if act is not None and act.plan == "idle" else 0
            if run >= LOST_AFTER:
                return name, t - run + 1
    return None


def check_handover(tr: Transcript) -> list[Finding]:
    """handover: a dead carrier's task is taken on by a free retriever that heard of it, and no task is done twice."""
    out: list[Finding] = []
    carries: dict[str, _Key | None] = {}
    done: Counter[_Key] = Counter()
    orphans: dict[_Key, tuple[str, int]] = {}  # a task whose carrier died: (carrier, tick)
    given = _given(tr)
    events = _events(tr)
    timeline = sorted(
        [(t, 0, n, None) for t, n in given] + [(e.tick, 1, e.creature, e) for e in events], key=lambda x: (x[0], x[1])
    )
    for t, _, name, ev in timeline:
        if ev is None:
            carries[name] = (name, t)
            for key in [k for k in orphans if k[0] == name]:
                del orphans[key]  # the operator gave the owner a newer task: the older one is superseded, not lost
            continue
        if ev.kind == "task_adopted":
            key = (ev.by or "", _tick_of(ev))
            carries[name] = key
            orphans.pop(key, None)
        elif ev.kind == "task_yielded":
            carries[name] = None
        elif ev.kind == "task_done":
            key_done = (ev.by, _tick_of(ev)) if ev.by is not None else carries.get(name)
            if key_done is not None:
                done[key_done] += 1
                if done[key_done] == 2:
                    out.append(
                        Finding("handover", t, f"{key_done[0]}'s task of tick {key_done[1]} was done twice", [name])
                    )
                carries[name] = None
        elif ev.kind in ("killed", "died"):
            key_dead = carries.pop(name, None)
            if key_dead is not None and not done[key_dead]:
                orphans[key_dead] = (name, t)
    for key, (carrier, t) in sorted(orphans.items(), key=lambda kv: kv[1][1]):
        if done[key] or any(k == key for k in carries.values()):
            continue
        idle = _idle_from(tr, carrier, t, _told(tr, key))
        if idle is not None:
            peer, since = idle
            out.append(
                Finding(
                    "handover",
                    t,
                    f"{key[0]}'s task of tick {key[1]} was lost with {carrier} at {t}: {peer} stood idle"
                    f" from {since} for {LOST_AFTER} ticks",
                    [carrier, peer],
                )
            )
    return out
