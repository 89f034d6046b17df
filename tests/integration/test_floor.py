"""The zero-work lockstep the fleet benchmark sets beside each fleet runs real processes and leaves none behind."""

from __future__ import annotations

import pytest
from fleet import pid_alive
from floor import OPTIONS, FloorMode, LoopImpl, Transport, floor_options, floor_run, option_label, options_table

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


@pytest.mark.parametrize("option", OPTIONS, ids=option_label)
def test_under_every_option_each_tick_gets_one_answer_from_each_process_and_none_is_lost(
    option: tuple[Transport, LoopImpl, bool],
) -> None:
    transport, loop_impl, batched = option
    out = floor_run(3, 100, warmup=20, transport=transport, loop_impl=loop_impl, batched=batched)
    assert out["repeats"] == 0
    assert out["answers_per_tick"] == 3.0  # no copy came a second way
    assert (out["transport"], out["loop"], out["batched"]) == option
    # With the driver as the router there is no router process, and no router CPU to count.
    assert len(out["pids"]) == (3 if transport == "direct" else 4)
    assert (out["router_cpu_us_per_tick"] is None) == (transport == "direct")
    assert not [pid for pid in out["pids"] if pid_alive(pid)]


def test_a_peer_lockstep_goes_on_without_its_router_so_every_message_takes_one_hop() -> None:
    out = floor_run(3, 200, warmup=20, transport="peer", loop_impl="uvloop", router_gone=True)
    assert out["repeats"] == 0 and out["answers_per_tick"] == 3.0
    assert out["router_cpu_us_per_tick"] is None
    assert not [pid for pid in out["pids"] if pid_alive(pid)]


def test_the_options_table_has_a_column_per_option_and_a_row_per_size() -> None:
    rows = floor_options([2], 30, 1)
    assert [r["option"] for r in rows] == [option_label(o) for o in OPTIONS]
    assert rows[0]["over_tcp_asyncio"] == 1.0 and rows[1]["over_tcp_uvloop"] == 1.0
    head, rule, row = options_table(rows)
    assert head.count("|") == rule.count("|") == row.count("|") == len(OPTIONS) + 2
    assert row.startswith("| 2 | ")
