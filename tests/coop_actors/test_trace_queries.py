"""`coop trace info|show|lost|why|diff|render` on small hand-built traces and on a synthetic lossy run."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import msgspec
import pytest
from helpers.synthetic import SynthOptions, synthetic_messages, synthetic_scenario

from coop_actors.trace.cli import TRACE_COMMANDS, add_trace_parser
from coop_actors.trace.explain import diff, why
from coop_actors.trace.foxglove import SceneBuilder
from coop_actors.trace.lost import lost
from coop_actors.trace.query import info, show
from coop_actors.trace.reader import TraceReader
from coop_actors.trace.render import render
from coop_actors.trace.rows import descendants
from coop_actors.trace.writer import TraceWriter
from protocol.faults import FaultPlan
from protocol.messages import (
    Act,
    BodyPose,
    Counters,
    Event,
    FaultDecisions,
    FaultItem,
    HelpClaim,
    HelpRequest,
    LocateRequest,
    Msg,
    MsgId,
    ObjectPose,
    Observation,
    Retrieve,
    Tick,
    WorldFrame,
)
from protocol.notation import parse_kinds, parse_partition
from protocol.radio import Radio

# One worker runs the whole file: its tests share a module-scoped fixture.
pytestmark = pytest.mark.xdist_group("test_trace_queries")

RUN = "hand-1-000000"
NAMES = ("b1", "r1", "r2", "r3")


def env(sender: str, seq: int, tick: int, inc: int = 1) -> dict[str, Any]:
    return {"run": RUN, "sender": sender, "inc": inc, "seq": seq, "tick": tick}


def write(path: Path, msgs: list[Msg], faults: FaultPlan | None = None) -> Path:
    scenario = {
        "name": "hand",
        "radius": 100,
        "faults": msgspec.to_builtins(faults or FaultPlan()),
        "creatures": [{"name": n, "kind": "retriever", "x": 0, "y": 0, "arm_length": 20} for n in NAMES],
    }
    w = TraceWriter(str(path), scenes=SceneBuilder())
    w.write_run(RUN, 1, "hand", msgspec.json.encode(scenario).decode())
    for m in msgs:
        w.add(m)
    w.finish()
    return path


def frame(t: int, events: list[Event] | None = None, x: int = 0, digest: str = "") -> WorldFrame:
    bodies = [BodyPose(n, x + 20 * i, 0, 0, 8, False, 0, None, True) for i, n in enumerate(NAMES)]
    return WorldFrame(
        **env("world", t, t, 0),
        radius=100,
        bodies=bodies,
        objects=[ObjectPose("Block2", "block", 10, 50, 50, 0, None)],
        events=events or [],
        digest=digest,
    )


def act(name: str, t: int, dropped: int = 0, plan: str = "", events: list[Event] | None = None) -> Act:
    return Act(**env(name, t, t), counters=Counters(rf_dropped=dropped), plan=plan, events=events or [])


def item(msg: Msg, kind: str, due: list[int], cause: str) -> FaultItem:
    return FaultItem(MsgId(msg.sender, msg.inc, msg.seq), kind, msg.tick, due, cause)


def hand_trace(path: Path) -> Path:
    """r3 asks b1 to locate Block2 (lost at b1), then gets stuck and asks for help (r2 claims; b1 is cut off)."""
    loc = LocateRequest(**env("r3", 0, 5), to="b1", origin="r3", object="Block2")
    help_req = HelpRequest(**env("r3", 1, 8), episode=1, x=10, y=0)
    claim = HelpClaim(**env("r2", 0, 9), to="r3", episode=1, cause=MsgId("r3", 1, 1))
    stuck = Event(tick=8, kind="stuck", creature="r3", object="Block2", x=10, y=0)
    msgs: list[Msg] = []
    for t in range(1, 13):
        msgs.append(Tick(**env("world", t, t, 0), roster=list(NAMES)))
        if t == 5:
            msgs.append(loc)
        if t == 8:
            msgs.append(help_req)
        if t == 9:
            msgs.append(claim)
        if t == 6:
            msgs.append(FaultDecisions(**env("b1", 6, 6), receiver="b1", items=[item(loc, "locate_req", [], "loss")]))
            msgs.append(
                FaultDecisions(**env("r1", 6, 6), receiver="r1", items=[item(loc, "locate_req", [6], "deliver")])
            )
        if t == 9:
            msgs.append(
                FaultDecisions(**env("b1", 9, 9), receiver="b1", items=[item(help_req, "help_req", [], "partition")])
            )
            msgs.append(
                FaultDecisions(**env("r2", 9, 9), receiver="r2", items=[item(help_req, "help_req", [9], "deliver")])
            )
        if t == 10:
            msgs.append(
                FaultDecisions(
                    **env("r3", 10, 10), receiver="r3", items=[item(claim, "help_claim", [10, 11], "duplicate")]
                )
            )
        for n in NAMES:
            plan = ("locating" if t < 8 else "waiting-for-help") if n == "r3" else "idle"
            msgs.append(
                act(
                    n,
                    t,
                    dropped=(1 if t >= 6 else 0) + (1 if t >= 9 else 0) if n == "b1" else 0,
                    plan=plan,
                    events=[stuck] if (n == "r3" and t == 8) else [],
                )
            )
        msgs.append(frame(t, [stuck] if t == 8 else []))
    return write(path, msgs)


@pytest.fixture
def hand(tmp_path: Path) -> TraceReader:
    r = TraceReader(str(hand_trace(tmp_path / "hand.mcap")))
    yield r  # type: ignore[misc]
    r.close()


def test_lost_lists_each_dropped_delivery_with_the_decision_that_dropped_it(hand: TraceReader) -> None:
    out = lost(hand)
    got = [(d["msg"], d["kind"], d["receiver"], d["cause"], d["addressed"]) for d in out["dropped"]]
    assert got == [("r3.1.0", "locate_req", "b1", "loss", True), ("r3.1.1", "help_req", "b1", "partition", True)]
    assert out["counts"]["by_cause"] == {"loss": 1, "partition": 1}


def test_lost_names_requests_nobody_answered_and_not_those_that_were(hand: TraceReader) -> None:
    out = lost(hand)
    assert [(u["msg"], u["kind"], u["dropped_at"]) for u in out["unanswered"]] == [
        ("r3.1.0", "locate_req", ["b1:loss"])
    ]


def test_lost_counts_equal_the_receivers_own_rf_dropped_counters(hand: TraceReader) -> None:
    check = lost(hand)["check"]
    assert check["equal"] and check["dropped_in_trace"] == check["rf_dropped_in_last_acts"] == 2
    assert check["per_incarnation"]["b1.1"] == {"trace": 2, "last_act": 2, "last_act_tick": 12}


def test_lost_of_one_kind_lists_only_that_kind_but_still_checks_every_drop(hand: TraceReader) -> None:
    out = lost(hand, kind="help_req")
    assert [d["msg"] for d in out["dropped"]] == ["r3.1.1"]
    assert out["unanswered"] == [] and out["check"]["equal"]


def test_why_gives_the_plan_open_requests_help_episode_faults_and_causal_chain(hand: TraceReader) -> None:
    out = why(hand, "r3", tick=11)
    assert out["plan"] == "waiting-for-help"
    assert [h["plan"] for h in out["plan_history"]] == ["locating", "waiting-for-help"]
    assert [r["msg"] for r in out["open_requests"]] == ["r3.1.0"]
    ep = out["help_episodes"][0]
    assert (ep["owner"], ep["episode"], ep["claims"], ep["status"]) == ("r3", 1, ["r2"], "open")
    assert [e["kind"] for e in out["events"]] == ["stuck"]
    assert out["faults"]["links"] == {"r2->r3": {"duplicate": 1}, "r3->b1": {"loss": 1, "partition": 1}}
    answer_chain = out["chains"][-1]
    assert [r["id"] for r in answer_chain] == ["r2.1.0", "r3.1.1"]


def test_why_before_the_help_request_shows_only_what_had_happened(hand: TraceReader) -> None:
    out = why(hand, "r3", tick=6)
    assert out["plan"] == "locating" and out["help_episodes"] == [] and out["events"] == []


def test_show_follow_gives_a_message_and_everything_it_caused(hand: TraceReader) -> None:
    assert descendants(hand, "r3.1.1") == {"r3.1.1", "r2.1.0"}
    rows = show(hand, follow="r3.1.1")["rows"]
    # Within a tick, lines keep the order the bus carried them in.
    assert [(r["tick"], r["kind"], r["id"]) for r in rows] == [
        (8, "help_req", "r3.1.1"),
        (9, "help_claim", "r2.1.0"),
        (9, "drop", "r3.1.1"),
        (10, "duplicate", "r2.1.0"),
    ]


def test_show_filters_by_creature_kind_and_ticks(hand: TraceReader) -> None:
    rows = show(hand, creature="r3", ticks=(8, 8))["rows"]
    assert {r["kind"] for r in rows} == {"help_req", "stuck", "plan"}
    assert all(r["tick"] == 8 for r in rows)
    rows = show(hand, kind="locate_req")["rows"]
    assert [(r["kind"], r["tick"]) for r in rows] == [("locate_req", 5), ("drop", 6)]
    assert [r["tick"] for r in show(hand)["rows"]] == sorted(r["tick"] for r in show(hand)["rows"])


def test_show_lists_an_operator_command_once_though_the_world_sent_its_observation_twice(tmp_path: Path) -> None:
    cmd = Retrieve(**env("operator", 7, 3, 0), creature="r3", object="Block2")
    obs = Observation(**env("world", 3, 3, 0), x=0, y=0, heading=0, speed=0, commands=[cmd], to="r3")
    tick = Tick(**env("world", 3, 3, 0), roster=list(NAMES))
    with TraceReader(str(write(tmp_path / "cmd.mcap", [obs, tick, obs, tick, frame(3)]))) as r:
        rows = show(r, kind="command")["rows"]
    assert [(row["tick"], row["to"]) for row in rows] == [(3, "r3")]
    assert "retrieve" in rows[0]["text"] and "object=Block2" in rows[0]["text"]


def test_show_lists_the_commands_of_a_trace_recorded_when_ticks_carried_every_observation(tmp_path: Path) -> None:
    cmd = Retrieve(**env("operator", 7, 3, 0), creature="r3", object="Block2")
    obs = Observation(**env("world", 3, 3, 0), x=0, y=0, heading=0, speed=0, commands=[cmd])
    old_tick = {**msgspec.to_builtins(Tick(**env("world", 3, 3, 0), roster=list(NAMES))), "obs": {"r3": obs}}
    w = TraceWriter(str(tmp_path / "old.mcap"))
    w.write_run(RUN, 1, "hand", "{}")
    w.add_raw("/world/tick", 3, 3, msgspec.json.encode(old_tick))
    w.finish()
    with TraceReader(str(tmp_path / "old.mcap")) as r:
        rows = show(r, kind="command")["rows"]
    assert [(row["tick"], row["to"]) for row in rows] == [(3, "r3")]


def test_diff_of_a_trace_with_itself_finds_no_divergence(hand: TraceReader) -> None:
    assert diff(hand, hand)["same"]


def test_diff_finds_the_first_tick_where_frames_differ_and_says_what(tmp_path: Path) -> None:
    def run(bump: int | None) -> list[Msg]:
        after = [bump is not None and t >= bump for t in range(20)]
        return [frame(t, x=3 if after[t] else 0, digest=f"d{t}-{bump if after[t] else 0}") for t in range(1, 20)]

    with (
        TraceReader(str(write(tmp_path / "a.mcap", run(None)))) as a,
        TraceReader(str(write(tmp_path / "b.mcap", run(7)))) as b,
    ):
        out = diff(a, b)
    assert out["first_tick"] == 7 and not out["same"]
    assert {d["name"] for d in out["differences"] if d["what"] == "body"} == set(NAMES)


def test_diff_without_digests_compares_acts_too(tmp_path: Path) -> None:
    def run(plan_at: int) -> list[Msg]:
        return [m for t in range(1, 10) for m in (act("r1", t, plan="b" if t >= plan_at else "a"), frame(t))]

    with (
        TraceReader(str(write(tmp_path / "a.mcap", run(99)))) as a,
        TraceReader(str(write(tmp_path / "b.mcap", run(4)))) as b,
    ):
        out = diff(a, b)
    assert out["first_tick"] == 4
    assert out["differences"] == [{"what": "act", "name": "r1", "fields": {"plan": {"a": "a", "b": "b"}}}]


LOSSY = SynthOptions(ticks=150, faults=FaultPlan(loss=0.3), locate_every=11, help_every=40)


def write_lossy(path: Path, chunk_size: int = 256 * 1024) -> Path:
    opts = LOSSY
    sc = synthetic_scenario(opts)
    w = TraceWriter(str(path), scenes=SceneBuilder(), chunk_size=chunk_size)
    w.write_run(opts.run_id, opts.seed, sc.name, msgspec.json.encode(sc).decode())
    for m in synthetic_messages(opts):
        w.add(m)
    w.finish()
    return path


@pytest.fixture(scope="module")
def lossy(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_lossy(tmp_path_factory.mktemp("lossy") / "lossy.mcap")


def test_under_30_percent_loss_lost_matches_every_creatures_counters_exactly(lossy: Path) -> None:
    with TraceReader(str(lossy)) as r:
        out = lost(r)
    ck = out["check"]
    assert ck["equal"] and ck["dropped_in_trace"] == out["counts"]["dropped"] > 50
    assert 0 < out["counts"]["listed"] < out["counts"]["dropped"]
    assert all(d["kind"] != "chirp" and d["addressed"] for d in out["dropped"])
    with TraceReader(str(lossy)) as r:
        every = lost(r, every=True)
    assert len(every["dropped"]) == every["counts"]["listed"] == out["counts"]["dropped"]
    assert ck["rf_dropped_in_byes"] == ck["dropped_in_trace"] + ck["decided_after_last_act"]
    assert {"locate_req", "help_req"} <= set(out["counts"]["by_kind"])


def test_info_from_the_recorders_totals_equals_info_from_reading_every_message(lossy: Path) -> None:
    with TraceReader(str(lossy)) as r:
        a, b = info(r), info(r, scan=True)
    assert a["source"] == "stats" and b["source"] == "scan"
    for key in ("run", "seed", "scenario", "faults", "ticks", "frames", "outcome", "senders", "links", "decisions"):
        assert a[key] == b[key], key
    assert a["faults"]["loss"] == 0.3 and a["ticks"] == 150
    assert a["links"]["w1->r1"]["delivered"] + a["links"]["w1->r1"]["dropped"] == a["links"]["w1->r1"]["deliver"] + a[
        "links"
    ]["w1->r1"].get("loss", 0)


def test_a_cut_trace_still_answers_info_lost_and_why(tmp_path: Path) -> None:
    cut = tmp_path / "cut.mcap"
    data = write_lossy(tmp_path / "full.mcap", chunk_size=16 * 1024).read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    with TraceReader(str(cut)) as r:
        assert not r.complete
        i = info(r)
        assert i["source"] == "scan" and 0 < i["frames"] <= 150 and i["messages"] > 0
        assert lost(r)["counts"]["dropped"] > 0
        assert why(r, "r1")["plan"]


def test_render_draws_png_frames_and_an_animated_gif(hand: TraceReader, tmp_path: Path) -> None:
    from PIL import Image

    out = render(hand, str(tmp_path / "png"), every=4)
    assert out["frames"] == 4 and all(Path(f).stat().st_size > 0 for f in out["files"])
    gif = tmp_path / "run.gif"
    out = render(hand, str(gif), ticks=(2, 9), every=2)
    with Image.open(gif) as im:
        assert im.n_frames == out["frames"] == 5


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str]:
    parser = argparse.ArgumentParser()
    add_trace_parser(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    code = TRACE_COMMANDS[args.command](args)
    return code, capsys.readouterr().out


def test_every_verb_prints_text_and_json_from_the_command_line(
    hand: TraceReader, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    f = hand.path
    for verb in (["info", f], ["show", f], ["lost", f], ["why", f, "r3"], ["diff", f, f]):
        # The hand-made injector decisions are not the seed's: the RF ledger flags them, so why exits 3.
        want = 3 if verb[0] == "why" else 0
        code, text = run_cli(["trace", *verb], capsys)
        assert code == want and text.strip(), verb
        code, doc = run_cli(["trace", *verb, "--json"], capsys)
        assert code == want and isinstance(json.loads(doc), dict), verb
    _code, text = run_cli(["trace", "why", f, "r3"], capsys)
    assert "waiting-for-help" in text and "claimed by r2" in text and "r3->b1" in text
    _code, text = run_cli(["trace", "lost", f], capsys)
    assert "r3.1.0" in text and "loss" in text and "(equal)" in text
    code, text = run_cli(["trace", "render", f, "--out", str(tmp_path / "x.gif"), "--every", "5"], capsys)
    assert code == 0 and "wrote 4 pictures" in text  # ticks 1, 6, 11 and the last one


def test_a_single_picture_is_one_picture(hand: TraceReader, capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    code, text = run_cli(["trace", "render", hand.path, "--ticks", "5", "--out", str(tmp_path / "t5.png")], capsys)
    assert code == 0 and text.startswith("wrote 1 picture to ")


def test_info_prints_the_faults_as_the_options_of_coop_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    plan = FaultPlan(
        loss=0.3,
        latency=(1, 3),
        radio=Radio(range=400.0, certain=200.0),
        kinds=parse_kinds(["help_req:loss=0.5"]),
        partitions=[parse_partition("10..20:b1/r1")],
    )
    _code, text = run_cli(["trace", "info", str(write(tmp_path / "faulty.mcap", [frame(1)], faults=plan))], capsys)
    [line] = [s for s in text.splitlines() if s.startswith("faults ")]
    assert line == (
        "faults --loss 0.3 --latency 1..3 --radio 400:200:linear --kind help_req:loss=0.5 --partition 10..20:b1/r1"
    )


def test_diff_prints_an_act_only_one_trace_has_as_short_text(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    def run(r2_acts_until: int) -> list[Msg]:
        r2 = [[act("r2", t, plan="homing")] if t <= r2_acts_until else [] for t in range(4)]
        return [m for t in range(1, 4) for m in (act("r1", t, plan="idle"), *r2[t], frame(t))]

    a, b = write(tmp_path / "a.mcap", run(3)), write(tmp_path / "b.mcap", run(1))
    code, text = run_cli(["trace", "diff", str(a), str(b)], capsys)
    assert code == 1 and "traces diverge at tick 2" in text
    [line] = [s for s in text.splitlines() if s.startswith("  act r2")]
    assert line.endswith(" | (none)") and "plan=homing" in line and "{" not in line, line
