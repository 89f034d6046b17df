"""The Foxglove bridge without a server: what it logs on which channel for the samples a live feed takes."""

from __future__ import annotations

import io
import sys
from pathlib import Path
from typing import Any

import jsonschema
import msgspec
import pytest
from mcap.reader import make_reader

from coop_actors.cli import main
from coop_actors.scenarios import resolve_scenario
from coop_actors.trace.channels import SCENE_TOPIC, TICK_NS
from coop_actors.trace.foxglove import SCENE_UPDATE_SCHEMA, SceneBuilder
from coop_actors.trace.recorder import _scene_builder
from coop_actors.trace.writer import TraceWriter
from coop_actors.view.foxglove_bridge import LIVE_TOPICS, FoxgloveBridge, channel_specs, scene_builder
from coop_actors.view.live import LiveFeed, scenario_members
from coop_actors.view.scene import Member
from protocol.codec import encode
from protocol.errors import DecodeError
from protocol.keys import Keys
from protocol.messages import (
    BodyPose,
    FaultDecisions,
    FaultItem,
    MsgId,
    ObjectPose,
    Verdict,
    Verdicts,
    WorldFrame,
)

RUN = "live-1-abcdef"
K = Keys(RUN)


class FakeChannel:
    """A channel that records what is logged on it; `subscribed` stands for a Foxglove client's subscription."""

    def __init__(self, subscribed: bool) -> None:
        self.subscribed = subscribed
        self.logged: list[tuple[bytes, int | None]] = []

    def has_sinks(self) -> bool:
        return self.subscribed

    def log(self, msg: bytes, *, log_time: int | None = None) -> None:
        self.logged.append((msg, log_time))


class FakeServer:
    def __init__(self) -> None:
        self.cleared = 0
        self.stopped = 0

    def clear_session(self) -> None:
        self.cleared += 1

    def stop(self) -> None:
        self.stopped += 1


class NoScenes(SceneBuilder):
    def scene(self, frame: WorldFrame, time_ns: int) -> dict[str, Any]:
        raise AssertionError("a scene was built that nobody subscribes to")


def env(sender: str, tick: int, inc: int = 0) -> dict[str, Any]:
    return {"run": RUN, "sender": sender, "inc": inc, "seq": tick, "tick": tick}


def world_frame(t: int) -> WorldFrame:
    bodies = [
        BodyPose("r3", -100 + t, 0, 0, 16, True, 90, None, True),
        BodyPose("b1", 150, 0, 0, 6, False, 0, None, True),
    ]
    objects = [ObjectPose("Block2", "block", 20, 60, 0, 0, None)]
    return WorldFrame(**env("world", t), radius=200, bodies=bodies, objects=objects)


def faults(tick: int) -> FaultDecisions:
    items = [FaultItem(MsgId("r3", 1, 0), "locate_req", tick, [tick + 1], "deliver")]
    return FaultDecisions(**env("b1", tick, inc=1), receiver="b1", items=items)


def bridged(subscribed: bool) -> tuple[FoxgloveBridge, dict[str, FakeChannel], LiveFeed, list[str]]:
    """A bridge on fake channels, attached to a feed; the last item collects the feed's rejects."""
    rejects: list[str] = []

    def reject(topic: str, key: str, exc: DecodeError, size: int) -> None:
        rejects.append(exc.reason)

    channels = {s.topic: FakeChannel(subscribed) for s in channel_specs()}
    bridge = FoxgloveBridge(channels)
    feed = LiveFeed(RUN, {"r3": Member("retriever", 40.0), "b1": Member("beacon")}, reject)
    return bridge, channels, feed, rejects


def test_the_channels_have_the_topics_schemas_and_encodings_the_mcap_writer_gives_them() -> None:
    out = io.BytesIO()
    writer = TraceWriter(out, scenes=SceneBuilder())
    writer.finish()
    summary = make_reader(io.BytesIO(out.getvalue())).get_summary()
    assert summary is not None
    in_mcap = {c.topic: (c, summary.schemas[c.schema_id]) for c in summary.channels.values()}
    specs = channel_specs()
    assert [s.topic for s in specs] == [SCENE_TOPIC, *LIVE_TOPICS]
    assert {"/world/frame", "/trace/faults", "/world/verdicts", "/ctl/proc_done"} <= set(LIVE_TOPICS)
    for s in specs:
        channel, schema = in_mcap[s.topic]
        assert (s.message_encoding, s.schema_name, s.schema_encoding, s.schema) == (
            channel.message_encoding,
            schema.name,
            schema.encoding,
            schema.data,
        ), s.topic


def test_a_frame_the_feed_takes_is_logged_with_the_traces_scene_of_it_at_the_frames_tick() -> None:
    bridge, channels, feed, _ = bridged(subscribed=True)
    on_raw = bridge.attach(feed)
    on_raw(K.trace_world, encode(world_frame(3)))
    assert feed.frame is not None and feed.frame.tick == 3  # the feed took it as it does without the bridge
    [(scene_data, scene_time)] = channels[SCENE_TOPIC].logged
    expected = SceneBuilder({"r3": "retriever", "b1": "beacon"}, {"r3": 40.0, "b1": 0.0}).scene(
        world_frame(3), 3 * TICK_NS
    )
    scene = msgspec.json.decode(scene_data)
    assert scene == expected and scene_time == 3 * TICK_NS
    jsonschema.validate(scene, SCENE_UPDATE_SCHEMA)
    r3 = next(e for e in scene["entities"] if e["id"] == "creature/r3")
    assert r3["cylinders"][0]["pose"]["position"]["x"] == -97.0 and len(r3["lines"]) == 2  # heading and arm
    [(frame_data, frame_time)] = channels["/world/frame"].logged
    assert msgspec.json.decode(frame_data, type=WorldFrame) == world_frame(3) and frame_time == 3 * TICK_NS
    assert bridge.logged == {SCENE_TOPIC: 1, "/world/frame": 1}


def test_nothing_is_built_or_logged_while_no_client_subscribes() -> None:
    bridge, channels, feed, _ = bridged(subscribed=False)
    on_raw = bridge.attach(feed)
    bridge.builder = NoScenes()
    on_raw(K.trace_world, encode(world_frame(1)))
    on_raw(K.trace_faults("b1"), encode(faults(1)))
    assert all(not ch.logged for ch in channels.values()) and bridge.logged == {}
    assert feed.frame is not None and feed.counts["b1"]["rf_delivered"] == 1


def test_fault_decisions_and_verdicts_go_on_their_trace_channels_as_the_trace_encodes_them() -> None:
    bridge, channels, feed, _ = bridged(subscribed=False)
    on_raw = bridge.attach(feed)
    channels["/trace/faults"].subscribed = channels["/world/verdicts"].subscribed = True
    on_raw(K.trace_faults("b1"), encode(faults(4)))
    verdicts = Verdicts(**env("world", 9), outcome="done", failed=[Verdict("safety", 4, "x")])
    on_raw(K.trace_world, encode(verdicts))
    assert channels["/trace/faults"].logged == [(msgspec.json.encode(faults(4)), 4 * TICK_NS)]
    assert channels["/world/verdicts"].logged == [(msgspec.json.encode(verdicts), 9 * TICK_NS)]
    assert feed.counts["b1"]["rf_delivered"] == 1 and feed.ended == "done"  # and the feed had them first
    assert not channels[SCENE_TOPIC].logged and not channels["/world/frame"].logged


def test_a_bad_sample_is_rejected_once_by_the_feed_and_logged_nowhere() -> None:
    bridge, channels, feed, rejects = bridged(subscribed=True)
    on_raw = bridge.attach(feed)
    on_raw(K.trace_world, b"\xc1 not msgpack")
    on_raw(K.trace_faults("b1"), encode(world_frame(2)))  # the world's frame under b1's key
    assert rejects == ["malformed", "wrong_sender"]
    assert all(not ch.logged for ch in channels.values()) and feed.frame is None


def test_the_next_run_clears_the_foxglove_session_and_close_stops_the_server_once() -> None:
    server = FakeServer()
    bridge, channels, feed, _ = bridged(subscribed=True)
    bridge.server = server  # type: ignore[assignment]
    bridge.attach(feed)
    assert server.cleared == 0
    other = LiveFeed("live-2-abcdef", {}, lambda *_: None)
    on_raw = bridge.attach(other)
    assert server.cleared == 1 and bridge.builder.kinds == {}  # the next run's scenes know nothing of the last's
    on_raw(Keys("live-2-abcdef").trace_world, encode(msgspec.structs.replace(world_frame(1), run="live-2-abcdef")))
    assert len(channels[SCENE_TOPIC].logged) == 1
    bridge.close()
    bridge.close()
    assert server.stopped == 1


def test_the_live_scene_knows_kinds_and_arms_as_the_recorders_does() -> None:
    live = scene_builder(scenario_members("paper"))
    recorded = _scene_builder(msgspec.to_builtins(resolve_scenario("paper")))
    assert live.kinds == recorded.kinds and live.kinds["b1"] == "beacon" and live.kinds["r3"] == "retriever"
    assert live.arm_lengths == recorded.arm_lengths and live.arm_lengths["r1"] == 40.0


def test_without_foxglove_sdk_the_flag_exits_2_saying_what_to_install(
    monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setitem(sys.modules, "foxglove", None)  # an import of it now fails as if it were not installed
    assert main(["view", RUN, "--foxglove"]) == 2
    err = capsys.readouterr().err
    assert "--foxglove needs the foxglove-sdk package" in err and "creature-coop[foxglove]" in err


@pytest.mark.parametrize(
    ("args", "says"),
    [
        ([RUN, "--foxglove", "70000"], "--foxglove 70000: must be 0..65535"),
        ([RUN, "--no-page"], "--no-page needs --foxglove"),
        (["TRACE", "--foxglove"], "--foxglove serves live runs"),
    ],
)
def test_bad_foxglove_arguments_exit_2_naming_what_is_wrong(
    args: list[str], says: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trace = tmp_path / "run.mcap"
    trace.write_bytes(b"")
    argv = [str(trace) if a == "TRACE" else a for a in args]
    assert main(["view", *argv]) == 2
    assert says in capsys.readouterr().err
