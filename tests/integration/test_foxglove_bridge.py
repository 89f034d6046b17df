"""Foxglove on a live fleet: `coop view RUN_ID --foxglove --no-page` beside `coop run paper`, and a client of it.

The client speaks Foxglove's WebSocket protocol with aiohttp: it reads the advertised channels,
subscribes, and decodes the binary message frames (opcode 1, subscription id, log time, payload).
Every process is stopped by its own pid.
"""

from __future__ import annotations

import asyncio
import json
import select
import signal
import socket
import struct
import subprocess
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import aiohttp
import msgspec
import pytest
from fleet import COOP, background_run, registered_run, wait_for

from coop_actors.trace.channels import SCENE_TOPIC, TICK_NS
from coop_actors.view.foxglove_bridge import FoxgloveBridge, channel_specs, scene_builder
from coop_actors.view.live import scenario_members
from protocol.errors import CoopError
from protocol.messages import BodyPose, ObjectPose, WorldFrame

pytestmark = pytest.mark.integration

# foxglove-sdk 0.30 speaks the protocol once named foxglove.websocket.v1 under this name, and refuses the old one.
SUBPROTOCOL = "foxglove.sdk.v1"
MESSAGE_DATA = 0x01
HEADER = struct.Struct("<BIQ")  # opcode, subscription id, log time in ns


@dataclass
class Received:
    """What a client got: the advertised channels by topic, and each subscribed topic's (log time, payload)."""

    channels: dict[str, dict[str, Any]] = field(default_factory=dict)
    messages: dict[str, list[tuple[int, Any]]] = field(default_factory=dict)


def positions(scene: dict[str, Any]) -> dict[str, tuple[float, float]]:
    """Where each creature's body is in a SceneUpdate."""
    out = {}
    for e in scene["entities"]:
        if e["id"].startswith("creature/"):
            p = e["cylinders"][0]["pose"]["position"]
            out[e["id"].split("/", 1)[1]] = (p["x"], p["y"])
    return out


async def advertised(ws: aiohttp.ClientWebSocketResponse, topics: set[str]) -> dict[str, dict[str, Any]]:
    """Read the server's text messages until every topic is advertised."""
    channels: dict[str, dict[str, Any]] = {}
    while not topics <= set(channels):
        msg = await ws.receive()
        assert msg.type == aiohttp.WSMsgType.TEXT, msg
        doc = json.loads(msg.data)
        if doc["op"] == "advertise":
            channels.update({c["topic"]: c for c in doc["channels"]})
    return channels


async def subscribe(
    ws: aiohttp.ClientWebSocketResponse, channels: dict[str, dict[str, Any]], topics: list[str]
) -> None:
    subs = [{"id": i, "channelId": channels[t]["id"]} for i, t in enumerate(topics)]
    await ws.send_str(json.dumps({"op": "subscribe", "subscriptions": subs}))


async def receive(ws: aiohttp.ClientWebSocketResponse, topics: list[str], got: Received) -> None:
    """Decode one message frame into got.messages (text messages from the server are skipped)."""
    msg = await ws.receive()
    if msg.type == aiohttp.WSMsgType.TEXT:
        return
    assert msg.type == aiohttp.WSMsgType.BINARY, msg
    op, sub, log_time = HEADER.unpack_from(msg.data)
    assert op == MESSAGE_DATA
    got.messages.setdefault(topics[sub], []).append((log_time, msgspec.json.decode(msg.data[HEADER.size :])))


@dataclass
class View:
    """A `coop view` process, the ws:// address it printed, and (once stopped) the rest of its output."""

    proc: subprocess.Popen[str]
    url: str = ""
    out: str = ""
    err: str = ""


@contextmanager
def foxglove_view(*args: str) -> Iterator[View]:
    """`coop view ARGS` in the background; stopped by its pid at the end, its output then in `out` and `err`."""
    proc = subprocess.Popen([*COOP, "view", *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    view = View(proc)
    try:
        assert proc.stdout is not None
        ready, _, _ = select.select([proc.stdout], [], [], 30)
        line = proc.stdout.readline() if ready else ""
        assert line.startswith("foxglove ws://127.0.0.1:"), (line, proc.poll())
        view.url = line.split()[1]
        yield view
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        view.out = proc.stdout.read() if proc.stdout is not None else ""
        view.err = proc.stderr.read() if proc.stderr is not None else ""
        for stream in (proc.stdout, proc.stderr):
            if stream is not None:
                stream.close()


async def test_foxglove_sees_the_live_fleets_scenes_as_the_trace_draws_them_with_its_creatures_moving(
    tmp_path: Path,
) -> None:
    # On a wall clock, so that the run lasts while the client connects: 40 Hz, as the browser test runs it.
    with background_run("paper", "--realtime", "40", "--no-trace", workdir=tmp_path / "run") as run:
        info = wait_for(lambda: registered_run(run.pid), 20, "the run to register")
        with foxglove_view(info["run_id"], "--scenario", "paper", "--foxglove", "--no-page") as view:
            topics = [SCENE_TOPIC, "/world/frame"]
            got = Received()
            async with aiohttp.ClientSession() as http, http.ws_connect(view.url, protocols=[SUBPROTOCOL]) as ws:
                assert ws.protocol == SUBPROTOCOL
                async with asyncio.timeout(60):
                    got.channels = await advertised(ws, set(topics))
                    await subscribe(ws, got.channels, topics)

                    def moved() -> bool:
                        scenes = [positions(s) for _t, s in got.messages.get(SCENE_TOPIC, [])]
                        return len(scenes) >= 2 and scenes[0] != scenes[-1]

                    def paired() -> bool:
                        times = {t for t, _f in got.messages.get("/world/frame", [])}
                        return any(t in times for t, _s in got.messages.get(SCENE_TOPIC, []))

                    while not (moved() and paired()):
                        await receive(ws, topics, got)
            assert run.poll() is None, "the run ended while Foxglove watched it"
    assert view.proc.returncode == 0, view.err[-2000:]
    assert "view http" not in view.out and "Traceback" not in view.err  # --no-page: no page was served

    scene_channel = got.channels[SCENE_TOPIC]
    spec = channel_specs()[0]
    assert (scene_channel["encoding"], scene_channel["schemaName"], scene_channel["schemaEncoding"]) == (
        spec.message_encoding,
        spec.schema_name,
        spec.schema_encoding,
    )
    assert json.loads(scene_channel["schema"]) == json.loads(spec.schema)
    scenes, frames = got.messages[SCENE_TOPIC], dict(got.messages["/world/frame"])
    first, last = positions(scenes[0][1]), positions(scenes[-1][1])
    assert set(first) == {"b1", "b2", "r1", "r2", "r3"}
    assert [n for n in first if first[n] != last[n]], "no creature moved between the first scene and the last"
    assert [t for t, _s in scenes] == sorted({t for t, _s in scenes}) and all(t % TICK_NS == 0 for t, _s in scenes)
    # A scene is what the trace's SceneBuilder draws of its frame, coloured by the scenario's kinds.
    builder = scene_builder(scenario_members("paper"))
    for t, scene in scenes:
        if t in frames:
            frame = msgspec.convert(frames[t], WorldFrame)
            assert frame.tick * TICK_NS == t and scene == builder.scene(frame, t)
    beacon = next(e for e in scenes[-1][1]["entities"] if e["id"] == "creature/b1")
    assert beacon["cylinders"][0]["color"]["g"] > beacon["cylinders"][0]["color"]["b"]  # the beacons' green


async def test_the_bridges_server_advertises_every_channel_as_the_trace_registers_it_and_sends_a_scene() -> None:
    bridge = FoxgloveBridge.start("127.0.0.1", 0)
    try:
        assert bridge.url.startswith("ws://127.0.0.1:") and not bridge.url.endswith(":0")
        specs = {s.topic: s for s in channel_specs()}
        async with aiohttp.ClientSession() as http, http.ws_connect(bridge.url, protocols=[SUBPROTOCOL]) as ws:
            async with asyncio.timeout(20):
                channels = await advertised(ws, set(specs))
                assert {
                    t: (c["encoding"], c["schemaName"], c["schemaEncoding"], c["schema"]) for t, c in channels.items()
                } == {
                    t: (s.message_encoding, s.schema_name, s.schema_encoding, s.schema.decode())
                    for t, s in specs.items()
                }
                await subscribe(ws, channels, [SCENE_TOPIC])
                while not bridge.scene.has_sinks():  # the server takes the subscription on its own threads
                    await asyncio.sleep(0.01)
                body = BodyPose("r1", 5, -7, 90, 10, False, 0, None, True)
                frame = WorldFrame(
                    run="r", sender="world", inc=0, seq=1, tick=12, radius=300, bodies=[body],
                    objects=[ObjectPose("C1", "cylinder", 15, 40, 0, 0, None)],
                )  # fmt: skip
                bridge.frame(frame)
                got = Received()
                while SCENE_TOPIC not in got.messages:
                    await receive(ws, [SCENE_TOPIC], got)
        [(t, scene)] = got.messages[SCENE_TOPIC]
        assert t == 12 * TICK_NS and scene == bridge.builder.scene(frame, t) and positions(scene) == {"r1": (5.0, -7.0)}
        assert bridge.logged == {SCENE_TOPIC: 1}  # nobody subscribed to /world/frame: nothing was sent on it
    finally:
        bridge.close()


def test_a_foxglove_port_in_use_is_refused_naming_it() -> None:
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        with pytest.raises(CoopError, match=f"cannot serve Foxglove on 127.0.0.1:{port}"):
            FoxgloveBridge.start("127.0.0.1", port)
