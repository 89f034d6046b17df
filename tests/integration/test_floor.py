"""The zero-work lockstep the fleet benchmark sets beside each fleet runs real processes and leaves none behind."""

from __future__ import annotations

import pytest
from fleet import pid_alive
from floor import FloorMode, floor_run

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("mode", ["loop", "thread"])
def test_every_tick_of_the_zero_work_lockstep_is_answered_by_every_process(mode: FloorMode) -> None:
    out = floor_run(3, 200, mode, warmup=20)
    assert out["ticks"] == 200
    assert out["repeats"] == 0  # no answer had to be asked for again: nothing was lost
    assert out["ticks_per_s"] > 0
    assert out["median_period_us"] > 0
    assert len(out["pids"]) == 4  # the router and three answering processes
    assert not [pid for pid in out["pids"] if pid_alive(pid)]
