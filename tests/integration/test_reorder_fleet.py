"""Reordering and per-kind faults over real processes: the world's RF ledger recomputes every held-back message."""

from __future__ import annotations

from pathlib import Path

import pytest
from fleet import coop

from coop_actors.trace.query import info
from coop_actors.trace.reader import TraceReader

pytestmark = pytest.mark.integration


def test_a_reordering_fleet_delivers_every_held_back_message_when_due_and_its_reproduce_line_says_so(
    tmp_path: Path,
) -> None:
    trace = tmp_path / "reorder.mcap"
    code, doc, err = coop("run", "paper", "--seed", "2", "--reorder", "0.3", "--trace", str(trace))
    assert doc, err[-2000:]
    # Reordering alone loses nothing: the run must succeed, with every check clean (exit 0).
    assert (code, doc["outcome"]) == (0, "done"), err[-2000:]
    assert [t["status"] for t in doc["tasks"]] == ["done", "done"]
    rf = doc["checks"]["rf_delivery"]
    assert rf["checked"] > 0 and rf["violations"] == [], rf["violations"][:5]
    assert "--reorder 0.3" in doc["reproduce"]
    with TraceReader(str(trace)) as r:
        decisions = info(r)["decisions"]
    held = sum(per.get("reorder", 0) + per.get("duplicate+reorder", 0) for per in decisions.values())
    assert held > 0, decisions
    assert all(per["dropped"] == 0 for per in decisions.values()), "reordering alone drops nothing"


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("--reorder", "1.5"), "coop run: --reorder: 1.5 is outside 0..1"),
        (("--kind", "help:loss=0.5"), "coop run: --kind 'help:loss=0.5': 'help' is not an RF message kind"),
        (("--kind", "help_req:loss=0.5", "--kind", "help_req:dup=1"), "help_req is given twice"),
    ],
)
def test_a_bad_reorder_or_kind_option_exits_2_naming_it_before_anything_starts(
    args: tuple[str, ...], message: str
) -> None:
    code, _, err = coop("run", "paper", *args, "--no-trace", check_json=False, timeout=60)
    assert code == 2 and message in err, err[-2000:]
