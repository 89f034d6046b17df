"""Ground-truth checkers: each a name, a one-line statement, and a pure function of a run's transcript.

They read what the world saw and what went over the radio, never a creature's word about
itself, and report every violation with its ticks, creatures and message ids.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial

import msgspec

from coop_actors.audit.coverage import coverage
from coop_actors.audit.handover import check_handover
from coop_actors.audit.maps import check_map_order, check_map_paths, check_map_provenance, check_map_ring
from coop_actors.audit.model import HOP_TIMEOUT, RETRIEVE_SPEED
from coop_actors.audit.radio import check_duplicates, check_help, check_incarnations, check_locate
from coop_actors.audit.robot import check_late_acts, check_power, check_robot_ledger, check_tow
from coop_actors.audit.run import check_ledger, check_lockstep
from coop_actors.audit.transcript import Decision, Transcript
from coop_actors.audit.vision import check_vision
from coop_actors.audit.world import check_objects, check_sensing, check_tasks
from protocol.summary import CheckResult, Finding, RunSummary

__all__ = ["CHECKERS", "Checker", "Decision", "Transcript", "audit", "audited"]


@dataclass(frozen=True, slots=True)
class Checker:
    """One ground-truth checker."""

    name: str
    statement: str
    run: Callable[[Transcript], list[Finding]]


def _checker(name: str, fn: Callable[..., list[Finding]], **params: float) -> Checker:
    doc = (fn.__doc__ or "").strip().split("\n")[0]
    return Checker(name, doc.split(": ", 1)[-1], partial(fn, **params) if params else fn)


CHECKERS: tuple[Checker, ...] = (
    _checker("help", check_help),
    _checker("locate", check_locate, hop_timeout=HOP_TIMEOUT),
    _checker("tasks", check_tasks, retrieve_speed=RETRIEVE_SPEED),
    _checker("duplicates", check_duplicates),
    _checker("incarnations", check_incarnations),
    _checker("sensing", check_sensing),
    _checker("objects", check_objects),
    _checker("lockstep", check_lockstep),
    _checker("rf_ledger", check_ledger),
    _checker("robot_ledger", check_robot_ledger),
    _checker("vision", check_vision),
    _checker("tow", check_tow),
    _checker("late_acts", check_late_acts),
    _checker("power", check_power),
    _checker("handover", check_handover),
    _checker("map_provenance", check_map_provenance),
    _checker("map_order", check_map_order),
    _checker("map_ring", check_map_ring),
    _checker("map_paths", check_map_paths),
)


def audit(tr: Transcript) -> dict[str, list[Finding]]:
    """Every checker's violations (an empty list: it found none)."""
    return {c.name: c.run(tr) for c in CHECKERS}


def audited(summary: RunSummary, tr: Transcript, keep: int = 20) -> RunSummary:
    """The summary with every checker's result in ``checks.audit`` (the first `keep` violations of each)."""
    results = {name: CheckResult(found[:keep], len(found), tr.last_tick) for name, found in audit(tr).items()}
    checks = msgspec.structs.replace(summary.checks, audit=results)
    return msgspec.structs.replace(summary, checks=checks, coverage=coverage(tr))
