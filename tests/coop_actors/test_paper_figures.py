"""The paper scenario's figures, read from what each ring returned (in-process engine, seed 1)."""

from __future__ import annotations

import math

import pytest

from coop_actors.audit.transcript import Transcript
from coop_actors.campaign.inproc import run_inproc
from coop_actors.scenarios import resolve_scenario
from protocol.messages import ObjectPose
from world_service.geometry import distance_to_object
from world_service.state import Obj


@pytest.fixture(scope="module")
def paper() -> Transcript:
    tr = Transcript(resolve_scenario("paper"), 1)
    assert run_inproc(tr.scenario, 1, tr).outcome == "done"
    return tr


def _obj(p: ObjectPose) -> Obj:
    return Obj(p.name, p.shape, float(p.size), float(p.x), float(p.y), float(p.heading))  # type: ignore[arg-type]


def returns(tr: Transcript, name: str) -> list[tuple[int, str]]:
    """(tick, what) for each ring return of a creature: the object or body nearest the point it returned."""
    out = []
    for (who, t), o in sorted(tr.obs.items(), key=lambda kv: kv[0][1]):
        before = tr.frames.get(t - 1)
        if who != name or o.proximity is None or before is None:
            continue
        me = next(b for b in before.bodies if b.name == name)
        a = math.radians(o.proximity.angle)
        px, py = me.x + o.proximity.distance * math.cos(a), me.y + o.proximity.distance * math.sin(a)
        near = [(distance_to_object(px, py, _obj(p)), p.name) for p in before.objects if p.held_by != name]
        near += [(math.hypot(px - b.x, py - b.y) - b.radius, b.name) for b in before.bodies if b.name != name]
        out.append((t, min(near)[1]))
    return out


def test_both_retrievers_encounter_triangle4_and_r1_gets_past_it_as_in_figures_2_and_3(paper: Transcript) -> None:
    r1 = returns(paper, "r1")
    r3 = returns(paper, "r3")
    met = [t for t, what in r1 if what == "Triangle4"]
    assert met and {"Triangle4", "Block2"} <= {what for _, what in r3}
    arrived = next(e.tick for f in paper.frames.values() for e in f.events if e.kind == "arrived")
    assert max(met) < arrived  # past the obstacles, it goes on to its destination


def test_r3_towing_cylinder1_home_swerves_around_r1_but_r1_never_senses_r3(paper: Transcript) -> None:
    # Figures 5-6 are one-sided here: r3's ring reaches 32, r1's only 20 (range_factor times radius).
    grasped = next(
        e.tick for f in paper.frames.values() for e in f.events if e.kind == "grasped" and e.creature == "r3"
    )
    assert [t for t, what in returns(paper, "r3") if what == "r1" and t > grasped]
    assert [what for _, what in returns(paper, "r1") if what.startswith("r")] == []
