"""Decoding rejects bad input with a reason and never lets anything else escape."""

from __future__ import annotations

import contextlib

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.codec import act_codec, cmd_codec, encode, obs_codec, rf_codec, tick_codec, trace_codec
from protocol.errors import DecodeError
from protocol.messages import Act, Chirp, LocateReply, LocateRequest, MsgId, Observation, Retrieve, Tick

RUN = "test-1-abc"
ALL_CODECS = [rf_codec, tick_codec, obs_codec, act_codec, cmd_codec, trace_codec]


def env(sender: str = "r3", seq: int = 0, tick: int = 1) -> dict[str, object]:
    return {"run": RUN, "sender": sender, "inc": 1, "seq": seq, "tick": tick}


def test_a_message_survives_a_round_trip_through_its_topic_codec() -> None:
    msg = LocateRequest(**env(), to="b1", origin="r3", object="Cylinder1", visited=["r3"])
    assert rf_codec.decode(encode(msg), RUN) == msg


def test_a_reply_names_the_request_it_answers() -> None:
    req = LocateRequest(**env(), to="b1", origin="r3", object="Cylinder1")
    reply = LocateReply(**env("b1"), to="r3", cause=MsgId(req.sender, req.inc, req.seq), found=True, object="Cylinder1")
    assert rf_codec.decode(encode(reply), RUN).cause == MsgId("r3", 1, 0)


def test_a_message_from_another_run_is_rejected_as_foreign() -> None:
    msg = Chirp(**{**env(), "run": "other-run"}, x=1, y=2)
    with pytest.raises(DecodeError) as err:
        rf_codec.decode(encode(msg), RUN)
    assert err.value.reason == "foreign_run"
    assert "other-run" in str(err.value)


def test_a_coordinate_outside_int16_is_rejected_with_its_path() -> None:
    data = encode({"type": "chirp", **env(), "x": 40000, "y": 0})
    with pytest.raises(DecodeError) as err:
        rf_codec.decode(data, RUN)
    assert err.value.reason == "malformed"
    assert "$.x" in str(err.value)


def test_an_angle_outside_0_to_359_is_rejected() -> None:
    data = encode({"type": "obs", **env("world"), "x": 0, "y": 0, "heading": 360, "speed": 0})
    with pytest.raises(DecodeError, match="heading"):
        obs_codec.decode(data, RUN)


def test_an_oversized_payload_is_rejected_before_it_is_parsed() -> None:
    with pytest.raises(DecodeError) as err:
        rf_codec.decode(b"\x00" * (rf_codec.max_payload + 1), RUN)
    assert err.value.reason == "oversized"


def test_a_message_published_under_another_creatures_key_is_rejected() -> None:
    msg = Chirp(**env("r1"), x=1, y=2)
    with pytest.raises(DecodeError) as err:
        rf_codec.decode(encode(msg), RUN, sender="r2")
    assert err.value.reason == "wrong_sender"


def test_a_message_of_another_topic_is_rejected_on_this_one() -> None:
    with pytest.raises(DecodeError):
        rf_codec.decode(encode(Tick(**env("world"))), RUN)
    with pytest.raises(DecodeError):
        cmd_codec.decode(encode(Act(**env())), RUN)


def test_new_fields_have_defaults_so_old_writers_still_decode() -> None:
    minimal = encode({"type": "act", **env()})
    act = act_codec.decode(minimal, RUN)
    assert act.speed == 0 and act.events == [] and act.heading is None


def test_operator_commands_decode_on_the_command_topic() -> None:
    cmd = Retrieve(**env("operator"), creature="r3", object="Cylinder1")
    assert cmd_codec.decode(encode(cmd), RUN) == cmd


def test_an_observation_round_trips_with_its_sensor_fields() -> None:
    obs = Observation(**env("world"), x=-3, y=4, heading=359, speed=5, proximity=None)
    assert obs_codec.decode(encode(obs), RUN) == obs


@settings(max_examples=300, deadline=None)
@given(data=st.binary(max_size=512))
def test_random_bytes_only_ever_raise_decode_error(data: bytes) -> None:
    for codec in ALL_CODECS:
        try:
            codec.decode(data, RUN)
        except DecodeError as exc:
            assert exc.reason in {"malformed", "oversized", "foreign_run", "wrong_sender"}


json_values = st.recursive(
    st.none() | st.booleans() | st.integers(min_value=-(2**40), max_value=2**40) | st.text(max_size=20),
    lambda children: st.lists(children, max_size=4) | st.dictionaries(st.text(max_size=8), children, max_size=4),
    max_leaves=12,
)


@settings(max_examples=200, deadline=None)
@given(
    tag=st.sampled_from(["chirp", "locate_req", "locate_reply", "help_req", "act", "obs", "tick", "retrieve"]),
    fields=st.dictionaries(
        st.sampled_from(["run", "sender", "inc", "seq", "tick", "x", "y", "to", "cause", "found", "heading"]),
        json_values,
        max_size=8,
    ),
)
def test_structurally_wrong_messages_only_ever_raise_decode_error(tag: str, fields: dict[str, object]) -> None:
    data = msgspec.msgpack.encode({"type": tag, **fields})
    for codec in ALL_CODECS:
        with contextlib.suppress(DecodeError):
            codec.decode(data, RUN)
