"""Replaying a recorded run: the index by tick, the scenes it gives, the renders, and the server that serves them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import msgspec
import pytest
from aiohttp.test_utils import TestClient, TestServer

from coop_actors.trace.reader import TraceError, TraceReader
from coop_actors.trace.render import out_kind, render
from coop_actors.trace.writer import TraceWriter
from coop_actors.view.replay import Replay, load_replay
from coop_actors.view.server import ViewState, make_app
from coop_actors.view.sources import ReplaySource
from protocol.errors import ScenarioError
from protocol.messages import (
    Act,
    BodyPose,
    Counters,
    Event,
    FaultDecisions,
    FaultItem,
    LocateRequest,
    Msg,
    MsgId,
    ObjectPose,
    Observation,
    Ping,
    Verdict,
    Verdicts,
    VisionResult,
    WorldFrame,
)

RUN = "hand-1-000000"
TICKS = 20
SCENARIO = {
    "name": "hand",
    "radius": 200,
    "creatures": [
        {"name": "b1", "kind": "beacon", "x": 150, "y": 0, "radius": 6, "vision_range": 500},
        {"name": "r2", "kind": "retriever", "x": 0, "y": 100, "arm_length": 30},
        {"name": "r3", "kind": "retriever", "x": -100, "y": 0, "radius": 16, "arm_length": 40},
    ],
    "objects": [{"name": "Block2", "shape": "block", "size": 20, "x": 60, "y": 0}],
}


def env(sender: str, tick: int, seq: int | None = None) -> dict[str, Any]:
    return {
        "run": RUN,
        "sender": sender,
        "inc": 1 if sender != "world" else 0,
        "seq": tick if seq is None else seq,
        "tick": tick,
    }


def r3_x(t: int) -> int:
    return -100 + 2 * t


def write_trace(path: Path) -> Path:
    """r3 drives east; it asks b1 to locate Block2 at tick 5 and gets stuck at 8; r2 claims; a verdict names tick 7."""
    loc = LocateRequest(**env("r3", 5, 0), to="b1", origin="r3", object="Block2")
    events = {
        8: [Event(tick=8, kind="help_requested", creature="r3", x=r3_x(8) + 20, y=0)],
        9: [Event(tick=9, kind="help_claimed", creature="r2", other="r3")],
        15: [Event(tick=15, kind="help_received", creature="r3", helper="r2")],
    }
    msgs: list[Msg] = []
    for t in range(1, TICKS + 1):
        ring = Ping(0, 30) if t >= 5 else None
        vision = [VisionResult("locate", True, "Block2", 60, 0)] if t == 7 else []
        for name, x in (("b1", 150), ("r2", 0), ("r3", r3_x(t - 1))):
            msgs.append(
                Observation(
                    **env("world", t),
                    x=x,
                    y=0,
                    heading=0,
                    speed=2,
                    to=name,
                    proximity=ring if name == "r3" else None,
                    vision=vision if name == "b1" else [],
                )
            )
        if t == 5:
            msgs.append(loc)
            msgs.append(
                FaultDecisions(
                    **env("b1", 5), receiver="b1", items=[FaultItem(MsgId("r3", 1, 0), "locate_req", 5, [6], "deliver")]
                )
            )
            msgs.append(
                FaultDecisions(
                    **env("r2", 5), receiver="r2", items=[FaultItem(MsgId("r3", 1, 0), "locate_req", 5, [], "loss")]
                )
            )
        for name in ("b1", "r2", "r3"):
            plan = "waiting-for-help" if name == "r3" and 8 <= t < 15 else "still-trying"
            msgs.append(Act(**env(name, t), plan=plan, counters=Counters(rf_sent=1 if name == "r3" and t >= 5 else 0)))
        bodies = [
            BodyPose("b1", 150, 0, 0, 6, False, 0, None, True),
            BodyPose("r2", 0, 100, 270, 10, False, 0, None, True),
            BodyPose("r3", r3_x(t), 0, 0, 16, False, 0, None, True),
        ]
        msgs.append(
            WorldFrame(
                **env("world", t),
                radius=200,
                bodies=bodies,
                objects=[ObjectPose("Block2", "block", 20, 60, 0, 0, None)],
                events=events.get(t, []),
                plans={"r3": "towing"} if t == 3 else {},
            )
        )
    msgs.append(Verdicts(**env("world", TICKS), outcome="done", failed=[Verdict("safety", 7, "r3 inside Block2")]))
    w = TraceWriter(str(path))
    w.write_run(RUN, 1, "hand", msgspec.json.encode(SCENARIO).decode())
    for m in msgs:
        w.add(m)
    w.finish()
    return path


@pytest.fixture
def trace(tmp_path: Path) -> Path:
    return write_trace(tmp_path / "hand.mcap")


@pytest.fixture
def replay(trace: Path) -> Replay:
    with TraceReader(str(trace)) as r:
        return load_replay(r)


def body(scene: dict[str, Any], name: str) -> dict[str, Any]:
    return next(b for b in scene["bodies"] if b["name"] == name)


def test_a_replay_indexes_every_recorded_tick_and_shows_each_frames_positions(replay: Replay) -> None:
    assert (replay.first, replay.last, replay.run, replay.outcome) == (1, TICKS, RUN, "done")
    for t in (1, 10, TICKS):
        assert (body(replay.scene(t), "r3")["x"], body(replay.scene(t), "r3")["y"]) == (r3_x(t), 0)


def test_a_tick_outside_the_recording_shows_the_nearest_recorded_one(replay: Replay) -> None:
    assert replay.scene(0)["tick"] == 1 and replay.scene(999)["tick"] == TICKS


def test_the_scene_at_a_tick_carries_its_ring_plan_counters_and_the_scenarios_kinds(replay: Replay) -> None:
    r3 = body(replay.scene(6), "r3")
    assert r3["ring"] == {"angle": 0, "distance": 30} and r3["kind"] == "retriever" and r3["ring_range"] == 32.0
    assert r3["plan"] == "still-trying" and r3["counters"]["rf_sent"] == 1
    assert body(replay.scene(9), "r3")["plan"] == "waiting-for-help"
    assert body(replay.scene(4), "b1")["kind"] == "beacon"


def test_messages_scans_and_help_episodes_appear_around_their_ticks(replay: Replay) -> None:
    at6 = replay.scene(6)
    assert [(m["to"], m["dropped"], m["overheard"]) for m in at6["messages"]] == [
        ("b1", False, False),
        ("r2", True, True),
    ]
    assert replay.scene(4)["messages"] == []
    assert [(s["creature"], s["object"]) for s in replay.scene(6)["scans"]] == [("b1", "Block2")]  # answered in obs 7
    assert replay.scene(9)["help"][0]["requester"] == "r3" and replay.scene(9)["help"][0]["helper"] == "r2"
    assert replay.scene(15)["help"] == []
    assert replay.scene(TICKS)["tally"] == {"deliver": 1, "loss": 1}


def test_the_replay_lists_every_event_and_the_worlds_verdicts(replay: Replay) -> None:
    hello = replay.hello()
    assert [e["kind"] for e in hello["events"]] == ["help_requested", "help_claimed", "help_received"]
    assert {"checker": "safety", "tick": 7, "detail": "r3 inside Block2"} in hello["violations"]


def test_a_trace_without_world_frames_cannot_be_replayed(tmp_path: Path) -> None:
    w = TraceWriter(str(tmp_path / "empty.mcap"))
    w.finish()
    with TraceReader(str(tmp_path / "empty.mcap")) as r, pytest.raises(TraceError, match="no world frames"):
        load_replay(r)


# ------------------------------------------------------------------ renders


def test_render_writes_one_picture_a_folder_of_frames_or_an_animation(trace: Path, tmp_path: Path) -> None:
    from PIL import Image

    with TraceReader(str(trace)) as r:
        one = render(r, str(tmp_path / "run.png"), ticks=(9, 9))
        folder = render(r, str(tmp_path / "frames"), every=5)
        gif = render(r, str(tmp_path / "run.gif"), every=4)
    assert one["files"] == [str(tmp_path / "run.png")] and (tmp_path / "run.png").is_file()
    with Image.open(tmp_path / "run.png") as im:
        assert im.size == (800, 880)  # the work area, and the legend below it
    assert folder["frames"] == 5 and sorted(p.name for p in (tmp_path / "frames").iterdir())[0] == "frame_000001.png"
    with Image.open(tmp_path / "run.gif") as im:
        assert im.n_frames == gif["frames"] == 6  # ticks 1, 5, 9, 13, 17 and the last


def test_a_render_has_the_pages_legend_and_labels_of_crowded_creatures_do_not_overlap(trace: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from coop_actors.trace.draw import draw_legend, draw_scene
    from coop_actors.view.legend import LEGEND

    with TraceReader(str(trace)) as r:
        scene = load_replay(r, checks=False).scene(9)
    x, y = scene["bodies"][0]["x"], scene["bodies"][0]["y"]
    for i, b in enumerate(scene["bodies"]):  # every creature nearly on one spot
        b.update(x=x + 2 * i, y=y)
    fig, ax = plt.subplots(figsize=(8, 8.8))
    try:
        draw_legend(fig)
        draw_scene(ax, scene, "crowded")
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
        names = {b["name"] for b in scene["bodies"]}
        boxes = [t.get_window_extent(renderer) for t in ax.texts if t.get_text().split(" ")[0] in names]
        legend = [t.get_text() for t in fig.legends[0].get_texts()]
    finally:
        plt.close(fig)
    assert len(boxes) == len(names) == 3
    for i, a in enumerate(boxes):
        for b in boxes[i + 1 :]:
            assert not a.overlaps(b), (a, b)
    assert legend == [m.label for m in LEGEND]


def test_an_out_that_is_neither_png_gif_nor_a_folder_is_refused() -> None:
    assert (out_kind("a.png"), out_kind("a.GIF"), out_kind("frames")) == ("png", "gif", "dir")
    with pytest.raises(ScenarioError, match=r"FILE\.png"):
        out_kind("run.jpg")


# ------------------------------------------------------------------ the server, in-process


@pytest.fixture
async def client(replay: Replay) -> Any:
    state = ViewState(ReplaySource(replay))
    async with TestClient(TestServer(make_app(state))) as c:
        yield c


async def test_the_server_serves_the_page_and_a_json_state(client: Any) -> None:
    page = await client.get("/")
    assert page.status == 200 and "coopView" not in await page.text()  # the script is a separate file
    script = await client.get("/static/view.js")
    assert script.status == 200 and "window.coopView" in await script.text()
    state = await (await client.get("/api/state")).json()
    assert state["mode"] == "replay" and state["run"] == RUN


async def test_a_replay_page_gets_the_run_once_and_the_scene_of_each_tick_it_asks_for(client: Any) -> None:
    async with client.ws_connect("/ws") as ws:
        hello = await ws.receive_json()
        assert hello["type"] == "hello" and hello["mode"] == "replay" and hello["replay"]["last"] == TICKS
        await ws.send_json({"type": "seek", "tick": 12, "id": 1})
        scene = await ws.receive_json()
        assert scene["type"] == "scene" and scene["tick"] == 12 and body(scene, "r3")["x"] == r3_x(12)


async def test_a_control_sent_to_a_replay_is_refused_and_counted(client: Any) -> None:
    async with client.ws_connect("/ws") as ws:
        await ws.receive_json()
        await ws.send_json({"type": "control", "id": 5, "control": {"op": "sleep", "creature": "r3"}})
        reply = await ws.receive_json()
        assert reply == {"type": "reply", "id": 5, "ok": False, "message": reply["message"]}
        assert "replay" in reply["message"]
        await ws.send_str("{not json")
        assert (await ws.receive_json())["ok"] is False
    state = await (await client.get("/api/state")).json()
    assert state["controls"]["rejected_by"] == {"replay": 1, "malformed": 1}


async def test_a_page_of_another_site_cannot_open_the_socket(client: Any) -> None:
    resp = await client.get(
        "/ws",
        headers={
            "Origin": "http://evil.example",
            "Upgrade": "websocket",
            "Connection": "Upgrade",
            "Sec-WebSocket-Version": "13",
            "Sec-WebSocket-Key": "dGhlIHNhbXBsZSBub25jZQ==",
        },
    )
    assert resp.status == 403
