"""The world bus profile: the world service's own session is the run's router (real processes, real Zenoh)."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from fleet import COOP, coop

pytestmark = pytest.mark.integration


def test_a_fleet_whose_world_is_the_router_gives_the_same_run_and_trace_as_one_with_a_router(tmp_path: Path) -> None:
    args = ("run", "paper", "--seed", "1", "--loss", "0.2", "--latency", "1..3")
    runs = {
        bus: coop(*args, "--bus", bus, "--trace", str(tmp_path / f"{bus}.mcap"), "--workdir", str(tmp_path / bus))
        for bus in ("router", "world")
    }
    assert all(code == 0 for code, _, _ in runs.values()), {b: e[-1000:] for b, (_, _, e) in runs.items()}
    router, world = runs["router"][1], runs["world"][1]
    assert world["trace_digest"] == router["trace_digest"]
    assert world["outcome"] == "done" and world["ticks"] == router["ticks"]
    # One process fewer: no router, and every process the launcher started ended by itself.
    roles = sorted(p["role"] for p in world["processes"])
    assert sorted(p["role"] for p in router["processes"]) == sorted([*roles, "router"])
    assert all(p["exit_code"] == 0 for p in world["processes"]), world["processes"]
    audit = world["checks"]["audit"]
    assert audit and all(c["violations"] == [] for c in audit.values()), audit
    assert world["checks"]["rf_delivery"]["violations"] == []
    # The recorder, a client of the world's session, has every frame from the first tick on.
    done = subprocess.run(
        [*COOP, "trace", "info", str(tmp_path / "world.mcap"), "--json"], capture_output=True, text=True, timeout=60
    )
    info = json.loads(done.stdout)
    assert info["frames"] == info["ticks"] == world["ticks"]


def test_a_secure_run_refuses_the_world_bus_naming_the_router_bus_it_needs(tmp_path: Path) -> None:
    code, _, err = coop("run", "paper", "--bus", "world", "--secure", str(tmp_path), check_json=False)
    assert code == 2
    assert "use --bus router, not world" in err
