"""The trace file: written with the mcap library, read back by it and by our reader, schemas that hold."""

from __future__ import annotations

import io
from pathlib import Path

import jsonschema
import msgspec
import pytest
from helpers.synthetic import SynthOptions, key_of, synthetic_messages, synthetic_scenario, synthetic_traffic
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader

from coop_actors.trace.channels import SCENE_TOPIC, decode_key, group_of, tick_of_time
from coop_actors.trace.foxglove import SCENE_SCHEMA_NAME, SCENE_UPDATE_SCHEMA, SceneBuilder
from coop_actors.trace.reader import TraceError, TraceReader
from coop_actors.trace.recorder import RecorderOptions, _Recorder
from coop_actors.trace.writer import TraceWriter
from protocol.codec import encode
from protocol.errors import DecodeError
from protocol.faults import FaultPlan
from protocol.keys import Keys
from protocol.messages import Observation, WorldFrame
from protocol.transport import RejectCounter

# One worker runs the whole file: its tests share a module-scoped fixture.
pytestmark = pytest.mark.xdist_group("test_trace_mcap")

OPTS = SynthOptions(ticks=60, faults=FaultPlan(loss=0.3), locate_every=9, help_every=25)


def write(path: Path, opts: SynthOptions = OPTS, chunk_size: int = 256 * 1024) -> int:
    sc = synthetic_scenario(opts)
    w = TraceWriter(str(path), scenes=SceneBuilder({c.name: c.kind for c in sc.creatures}), chunk_size=chunk_size)
    w.write_run(opts.run_id, opts.seed, sc.name, msgspec.json.encode(sc).decode())
    n = 0
    for m in synthetic_messages(opts):
        w.add(m)
        n += 1
    w.finish()
    return n


@pytest.fixture(scope="module")
def trace(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, int]:
    path = tmp_path_factory.mktemp("trace") / "synthetic.mcap"
    return path, write(path)


def test_the_mcap_library_reads_every_record_of_a_trace_with_valid_crcs(trace: tuple[Path, int]) -> None:
    path, written = trace
    with open(path, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
    kinds = {type(r).__name__ for r in records}
    assert {"Header", "Schema", "Channel", "Message", "Metadata", "ChunkIndex", "Statistics", "Footer"} <= kinds
    messages = sum(1 for r in records if isinstance(r, Message))
    assert messages == written + OPTS.ticks  # every message plus one scene per world frame


def test_our_reader_yields_exactly_what_the_mcap_library_yields(trace: tuple[Path, int]) -> None:
    path, _ = trace
    with open(path, "rb") as f:
        everything = make_reader(f).iter_messages(log_time_order=False)
        theirs = sorted((c.topic, m.log_time, m.data) for _s, c, m in everything)
    with TraceReader(str(path)) as r:
        ours = sorted(r.messages())
        assert r.complete
    assert ours == theirs


def test_every_message_validates_against_its_channels_json_schema(trace: tuple[Path, int]) -> None:
    path, _ = trace
    validators: dict[int, jsonschema.protocols.Validator] = {}
    seen: set[str] = set()
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages(log_time_order=False):
            assert schema is not None and schema.encoding == "jsonschema" and channel.message_encoding == "json"
            if channel.id not in validators:
                doc = msgspec.json.decode(schema.data)
                cls = jsonschema.validators.validator_for(doc)
                cls.check_schema(doc)
                validators[channel.id] = cls(doc)
            validators[channel.id].validate(msgspec.json.decode(message.data))
            seen.add(channel.topic)
    assert {
        "/world/tick",
        "/world/obs",
        "/world/frame",
        "/act/act",
        "/trace/faults",
        "/rf/chirp",
        "/rf/locate_req",
        "/rf/help_req",
        SCENE_TOPIC,
    } <= seen


def test_the_scene_channel_is_a_foxglove_scene_update_that_conforms_to_its_schema(trace: tuple[Path, int]) -> None:
    path, _ = trace
    jsonschema.Draft202012Validator.check_schema(SCENE_UPDATE_SCHEMA)
    validator = jsonschema.Draft202012Validator(SCENE_UPDATE_SCHEMA)
    n = 0
    with open(path, "rb") as f:
        for schema, _channel, message in make_reader(f).iter_messages(topics=[SCENE_TOPIC], log_time_order=False):
            assert schema is not None and schema.name == SCENE_SCHEMA_NAME
            doc = msgspec.json.decode(message.data)
            validator.validate(doc)
            ids = {e["id"] for e in doc["entities"]}
            assert "work_area" in ids and "creature/r1" in ids and any(i.startswith("object/") for i in ids)
            assert all(e["frame_id"] == "world" for e in doc["entities"])
            n += 1
    assert n == OPTS.ticks


def test_a_scene_entity_shows_the_arm_and_the_tow_link_of_a_creature_holding_an_object() -> None:
    from protocol.messages import BodyPose, ObjectPose

    f = WorldFrame(
        run="r-1",
        sender="world",
        inc=0,
        seq=5,
        tick=5,
        radius=100,
        bodies=[BodyPose("r2", 10, 0, 90, 12, True, 0, "Triangle4", True)],
        objects=[ObjectPose("Triangle4", "triangle", 20, 50, 0, 0, "r2")],
    )
    scene = SceneBuilder(arm_lengths={"r2": 40}).scene(f, 5_000_000)
    jsonschema.Draft202012Validator(SCENE_UPDATE_SCHEMA).validate(scene)
    body = next(e for e in scene["entities"] if e["id"] == "creature/r2")
    assert len(body["lines"]) == 3  # heading, arm, tow link
    arm = body["lines"][1]["points"]
    assert arm[0]["x"] == pytest.approx(22) and arm[1]["x"] == pytest.approx(62)
    assert scene["entities"][0]["timestamp"] == {"sec": 0, "nsec": 5_000_000}


def test_trace_time_is_the_tick_in_milliseconds_so_the_timeline_reads_in_ticks(trace: tuple[Path, int]) -> None:
    path, _ = trace
    with TraceReader(str(path)) as r:
        for _topic, t, data in r.messages(["/world/frame"]):
            assert tick_of_time(t) == msgspec.json.decode(data)["tick"]


def test_each_chunk_holds_one_topic_family_so_readers_skip_the_others(trace: tuple[Path, int]) -> None:
    path, _ = trace
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    for ci in summary.chunk_indexes:
        groups = {group_of(summary.channels[cid].topic) for cid in ci.message_index_offsets}
        assert len(groups) == 1, groups


def test_the_run_metadata_names_run_seed_and_the_resolved_scenario(trace: tuple[Path, int]) -> None:
    path, _ = trace
    with TraceReader(str(path)) as r:
        meta = r.metadata("run")
    assert meta is not None
    assert meta["run_id"] == OPTS.run_id and meta["seed"] == "1" and meta["scenario"] == "synthetic"
    assert msgspec.json.decode(meta["scenario_json"])["faults"]["loss"] == 0.3


def test_a_file_cut_mid_chunk_is_read_up_to_the_last_tick_its_complete_chunks_hold_whole(tmp_path: Path) -> None:
    full = tmp_path / "full.mcap"
    write(full, chunk_size=8 * 1024)
    with open(full, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and len(summary.chunk_indexes) > 6
    target = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)[5]
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(full.read_bytes()[: target.chunk_start_offset + target.chunk_length // 2])
    expected = []
    with open(cut, "rb") as f, pytest.raises((McapError, EOFError, ValueError)):
        for rec in StreamReader(f).records:
            if isinstance(rec, Message):
                expected.append((rec.channel_id, rec.log_time, rec.data))
    with TraceReader(str(cut)) as r:
        assert not r.complete
        got = list(r.messages())
        assert r.metadata("run") is not None
        whole = r.cut_at
    # Of what the complete chunks hold, exactly the ticks every channel holds whole are read.
    assert whole is not None and whole > 0
    kept = [(t, d) for _c, t, d in expected if tick_of_time(t) <= whole]
    assert 0 < len(got) == len(kept) < len(expected)
    assert sorted((t, d) for _topic, t, d in got) == sorted(kept)


def test_a_file_that_is_not_mcap_is_refused_with_a_clear_error(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not an mcap file at all")
    with pytest.raises(TraceError, match="not an MCAP file"):
        TraceReader(str(bad))
    with pytest.raises(TraceError, match="cannot open"):
        TraceReader(str(tmp_path / "missing.mcap"))


def test_every_key_of_the_run_decodes_with_its_topic_codec_and_others_are_ignored() -> None:
    keys = Keys(OPTS.run_id)
    for target, m in synthetic_traffic(OPTS):
        got = decode_key(keys, key_of(keys, target, m), encode(m))
        assert got == m
    assert decode_key(keys, keys.alive("r1"), b"") is None
    assert decode_key(keys, keys.cmd, b"\x80") is None


def test_an_observation_is_recorded_for_the_creature_its_key_names_and_refused_under_another_key() -> None:
    keys = Keys(OPTS.run_id)
    obs = Observation(run=OPTS.run_id, sender="world", inc=0, seq=4, tick=4, x=1, y=2, heading=0, speed=0)
    got = decode_key(keys, keys.obs("r2"), encode(obs))
    assert isinstance(got, Observation) and got.to == "r2"
    with pytest.raises(DecodeError) as err:
        decode_key(keys, keys.obs("r1"), encode(msgspec.structs.replace(obs, to="r2")))
    assert err.value.reason == "wrong_receiver"


def test_a_recorded_tick_holds_no_observation(trace: tuple[Path, int]) -> None:
    path, _ = trace
    with TraceReader(str(path)) as r:
        ticks = [msgspec.json.decode(d) for _topic, _t, d in r.messages(["/world/tick"])]
        owners = {msgspec.json.decode(d)["to"] for _topic, _t, d in r.messages(["/world/obs"])}
    assert ticks and all(set(t) <= {"type", "run", "sender", "inc", "seq", "tick", "sent", "roster"} for t in ticks)
    assert owners == {c.name for c in synthetic_scenario(OPTS).creatures}


def test_a_bad_payload_is_counted_and_logged_and_never_stops_the_recorder(tmp_path: Path) -> None:
    class FakeBus:
        rejects = RejectCounter()

    w = TraceWriter(str(tmp_path / "r.mcap"))
    opts = RecorderOptions(OPTS.run_id, 1, "", str(tmp_path / "r.mcap"), ["tcp/127.0.0.1:1"])
    rec = _Recorder(opts, w, FakeBus())  # type: ignore[arg-type]
    keys = Keys(OPTS.run_id)
    rec.on_raw(keys.act("r1"), b"\xc1 not msgpack")
    good = next(m for _t, m in synthetic_traffic(OPTS) if type(m).__name__ == "Act")
    rec.on_raw(keys.act("r2"), encode(good))  # published under another creature's key
    rec.on_raw(keys.act(good.sender), encode(good))
    w.finish()
    assert FakeBus.rejects.by_reason == {"trace:malformed": 1, "trace:wrong_sender": 1}
    assert rec.summary()["written"] == 1
    with pytest.raises(DecodeError):
        decode_key(keys, keys.tick, b"\x00")


def test_a_writer_on_a_stream_leaves_the_stream_open_and_finish_is_idempotent() -> None:
    buf = io.BytesIO()
    w = TraceWriter(buf)
    w.finish()
    w.finish()
    assert not buf.closed and buf.getvalue().startswith(b"\x89MCAP0\r\n")
