"""The fixed set of runs keeps its recorded trace digests (tests/data/digests.json), in the in-process engine.

The same digests come from real fleets (`python benchmarks/digests.py check tests/data/digests.json`);
a change that means to alter behaviour re-records them with `record` and says so.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from helpers.benchmarks import load

pytestmark = pytest.mark.grid  # the mutation grid and the recorded digests: make test, not test-fast

ROOT = Path(__file__).resolve().parents[2]
RECORDED: dict[str, str] = json.loads((ROOT / "tests" / "data" / "digests.json").read_text())


DIGESTS = load("digests")


def test_the_recorded_set_is_every_built_in_scenario_with_seeds_1_to_3_with_and_without_faults() -> None:
    assert sorted(RECORDED) == sorted(f"{sc} {seed} {f}" for sc, seed, f in DIGESTS.runs())


@pytest.mark.parametrize("key", sorted(RECORDED))
def test_a_recorded_run_gives_its_recorded_digest(key: str) -> None:
    scenario, seed, faults = key.split()
    assert DIGESTS.inproc_digest(scenario, int(seed), faults) == RECORDED[key]


def test_a_crowded_swarm_gives_the_same_digest_with_the_spatial_index_and_with_every_pair(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from bench_fleet import swarm_scenario

    from coop_actors.campaign.inproc import run_inproc
    from protocol.scenario import parse_scenario
    from world_service import geometry

    # 80 wanderers packed close (radius 300): rings, encounters and collisions all happen, past SPATIAL_FROM.
    sc = parse_scenario(swarm_scenario(80, 80, radius=300.0))
    assert len(sc.creatures) >= geometry.SPATIAL_FROM
    indexed = run_inproc(sc, 1)
    monkeypatch.setattr(geometry, "SPATIAL_FROM", 10**9)
    every_pair = run_inproc(sc, 1)
    assert indexed.trace_digest == every_pair.trace_digest
    assert sum(1 for e in indexed.events if e.kind == "encounter") > 0
