"""A space map lives within its creature's budget: tight-budget still ends its errands, and the map costs state."""

from __future__ import annotations

import msgspec

from coop_actors.audit import Transcript
from coop_actors.campaign.inproc import run_inproc
from coop_actors.scenarios import resolve_scenario
from protocol.messages import MapReport


def _run(name: str, navigation: str) -> tuple[Transcript, dict[str, int]]:
    sc = msgspec.structs.replace(resolve_scenario(name), navigation=navigation)
    tr = Transcript(sc, 1)
    summary = run_inproc(sc, 1, tr)
    assert summary.outcome == "done", summary.tasks
    assert {k: v.count for k, v in summary.checks.audit.items() if v.count} == {}
    assert not [e for e in summary.events if e.kind == "brain_error"]
    peak: dict[str, int] = {}
    for by in tr.acts.values():
        for act in by.values():
            peak[act.sender] = max(peak.get(act.sender, 0), act.state_bytes)
    return tr, peak


def test_tight_budget_under_space_maps_trims_the_map_counts_each_trim_and_still_ends_done() -> None:
    tr, peak = _run("tight-budget", "map")
    budget = {c.name: c.budget.state_bytes for c in tr.scenario.creatures}
    assert all(peak[n] <= budget[n] for n in peak)  # the loop trimmed every memory to fit
    last = {a.sender: a for a in tr.all_acts()}
    assert last["r3"].counters.state_trims > 0
    assert any(e.kind == "path_planned" for a in tr.all_acts() for e in a.events)


def test_a_map_guided_retriever_plans_paths_and_its_map_is_in_the_state_it_keeps() -> None:
    tr, _ = _run("maps", "map")
    plans = [e for a in tr.all_acts() for e in a.events if e.kind == "path_planned"]
    updates = [e for a in tr.all_acts() for e in a.events if e.kind == "map_update"]
    assert plans and {e.reason for e in updates} >= {"sensed", "located"}
    reports = [m for m in tr.rf if isinstance(m, MapReport)]
    assert reports, "a retriever that let go of its tow broadcast what moved"
    objects = {o.name for o in tr.frames[tr.last_tick].objects}  # the scenario's and the operator's
    assert all(m.object in objects and (m.from_x, m.from_y) != (m.to_x, m.to_y) for m in reports)
