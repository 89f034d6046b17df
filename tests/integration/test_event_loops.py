"""The processes' event loop changes how fast a run goes, never what it does."""

from __future__ import annotations

import os

import pytest
from fleet import coop

pytestmark = pytest.mark.integration


def test_a_fleet_on_asyncios_own_loop_gives_the_uvloop_fleets_digest() -> None:
    fast = coop("run", "paper", "--seed", "2", "--loss", "0.2", "--latency", "1..3", "--no-trace")
    plain = coop(
        "run",
        "paper",
        "--seed",
        "2",
        "--loss",
        "0.2",
        "--latency",
        "1..3",
        "--no-trace",
        env={**os.environ, "COOP_LOOP": "asyncio"},
    )
    assert fast[0] == plain[0] == 0, fast[2] + plain[2]
    assert fast[1]["trace_digest"] == plain[1]["trace_digest"]
