"""Real fleets keep the recorded digests (tests/data/digests.json), for one entry of every built-in scenario.

The in-process engine is held to all 117 entries (tests/coop_actors/test_inproc_digests.py); this holds
fleets of real processes over Zenoh to a sample that walks every scenario, every seed and every fault set
(`python benchmarks/digests.py check tests/data/digests.json` runs all 117 as fleets).
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fleet import coop
from helpers.benchmarks import load

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
RECORDED: dict[str, str] = json.loads((ROOT / "tests" / "data" / "digests.json").read_text())
DIGESTS = load("digests")  # its fault sets, as `benchmarks/digests.py check` runs them


def _sample() -> list[str]:
    """One entry per scenario, its seed and fault set turning over, so that all three of each appear."""
    scenarios = sorted({k.split()[0] for k in RECORDED})
    kinds = ("none", "faults", "robot")
    return [f"{sc} {i % 3 + 1} {kinds[(i // 3 + i) % 3]}" for i, sc in enumerate(scenarios)]


def test_the_sample_walks_every_scenario_seed_and_fault_set() -> None:
    sample = _sample()
    assert all(k in RECORDED for k in sample)
    assert {k.split()[0] for k in sample} == {k.split()[0] for k in RECORDED}
    assert {k.split()[1] for k in sample} == {"1", "2", "3"} and {k.split()[2] for k in sample} == {
        "none",
        "faults",
        "robot",
    }


@pytest.mark.parametrize("key", _sample())
def test_a_fleet_gives_the_recorded_digest(key: str) -> None:
    scenario, seed, faults = key.split()
    code, doc, err = coop("run", scenario, "--seed", seed, *DIGESTS.FAULTS[faults], "--no-trace")
    assert doc, err[-2000:]
    assert doc["trace_digest"] == RECORDED[key], f"{key}: exit {code}"
