"""Space maps in real fleets: the in-process digest, the recorded one, and the maps' checkers on the fleet's trace."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import pytest
from fleet import coop
from helpers.benchmarks import load

from coop_actors.campaign.inproc import run_inproc
from coop_actors.scenarios import resolve_scenario

pytestmark = pytest.mark.integration

ROOT = Path(__file__).resolve().parents[2]
RECORDED: dict[str, str] = json.loads((ROOT / "tests" / "data" / "digests.json").read_text())
DIGESTS = load("digests")
MAP_CHECKERS = ("map_provenance", "map_order", "map_ring", "map_paths")


def test_a_map_fleet_under_loss_latency_and_duplication_keeps_its_recorded_digest_and_its_maps_pass_every_check(
    tmp_path: Path,
) -> None:
    trace = tmp_path / "maps.mcap"
    code, doc, err = coop("run", "maps", "--seed", "1", *DIGESTS.FAULTS["faults"], "--trace", str(trace))
    assert doc, err[-2000:]
    assert doc["trace_digest"] == RECORDED["maps 1 faults"], f"exit {code}"
    audit = doc["checks"]["audit"]
    assert all(audit[name]["count"] == 0 and audit[name]["checked"] > 0 for name in MAP_CHECKERS), audit
    kinds = {e["kind"] for e in doc["events"]}
    assert {"map_update", "path_planned"} <= kinds


def test_coop_run_navigation_map_gives_the_in_process_engines_digest_and_says_so_in_its_reproduce_line() -> None:
    code, doc, err = coop("run", "paper", "--seed", "2", "--navigation", "map", "--no-trace")
    assert code == 0, err[-2000:]
    sc = msgspec.structs.replace(resolve_scenario("paper"), navigation="map")
    assert doc["trace_digest"] == run_inproc(sc, 2).trace_digest
    assert "--navigation map" in doc["reproduce"]
    reactive = run_inproc(resolve_scenario("paper"), 2).trace_digest
    assert doc["trace_digest"] != reactive
