"""A radio with a range, in real processes: a request hops through another creature, and drops say why."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path
from typing import Any

import pytest
from fleet import COOP, coop

from coop_actors.audit.from_trace import transcript_of
from protocol.messages import LocateReply, LocateRequest

pytestmark = pytest.mark.integration
RUN_TEXT: dict[str, Any] = {"capture_output": True, "text": True, "timeout": 60}


def test_a_locate_request_out_of_the_beacons_range_hops_through_another_creature_and_back(tmp_path: Path) -> None:
    trace = tmp_path / "relay.mcap"
    code, doc, err = coop("run", "relay", "--seed", "1", "--trace", str(trace))
    assert code == 0, err
    located = next(e for e in doc["events"] if e["kind"] == "located")
    assert (located["creature"], located["by"], located["hops"]) == ("r1", "b1", 2)
    assert doc["checks"]["audit"] and all(not r["violations"] for r in doc["checks"]["audit"].values())
    assert doc["checks"]["rf_delivery"]["violations"] == []
    tr = transcript_of(trace)
    first = sorted((m for m in tr.rf if isinstance(m, LocateRequest | LocateReply)), key=lambda m: (m.tick, m.sender))
    legs = [(type(m).__name__, m.sender, m.to) for m in first[:4]]
    assert legs == [
        ("LocateRequest", "r1", "r2"),
        ("LocateRequest", "r2", "b1"),
        ("LocateReply", "b1", "r2"),
        ("LocateReply", "r2", "r1"),
    ]
    # Before r1 set off, r1 and b1 never hear each other: the medium carries nothing between them, so no
    # injector decides it, and the trace tools recompute those drops from the frames as out of range.
    early = [d for d in tr.decisions if {d.item.msg.sender, d.receiver} == {"r1", "b1"} and d.item.sent_tick <= 20]
    assert early == []
    lost = subprocess.run(
        [*COOP, "trace", "lost", str(trace), "--json", "--all"], capture_output=True, text=True, timeout=60
    )
    assert lost.returncode == 0, lost.stderr
    doc_lost = json.loads(lost.stdout)
    assert doc_lost["counts"]["by_cause"].get("out_of_range", 0) > 0
    pair = [r for r in doc_lost["dropped"] if {r["sender"], r["receiver"]} == {"r1", "b1"} and r["sent_tick"] <= 20]
    assert pair and {r["cause"] for r in pair} == {"out_of_range"}
    assert doc_lost["check"]["equal"]  # the injectors' traced drops still equal their own counters
    why = subprocess.run([*COOP, "trace", "why", str(trace), "r1", "--tick", "20", "--json"], **RUN_TEXT)
    assert why.returncode == 0, why.stderr
    assert json.loads(why.stdout)["faults"]["links"]["b1->r1"]["out_of_range"] > 0
    info = subprocess.run([*COOP, "trace", "info", str(trace), "--json"], **RUN_TEXT)
    assert info.returncode == 0, info.stderr
    link = json.loads(info.stdout)["links"]["r1->b1"]
    assert link["out_of_range"] > 0 and link["dropped"] >= link["out_of_range"]
