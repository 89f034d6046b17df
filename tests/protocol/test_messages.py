"""The message face: every room's names exported once, and kinds checked against their fixed sets on decode."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path
from typing import Any, cast, get_args

import pytest

import protocol.messages as messages
from protocol.codec import act_codec, encode, trace_codec
from protocol.errors import DecodeError
from protocol.kinds import CREATURE_KINDS, EVENT_KINDS, RETIRED_EVENT_KINDS
from protocol.messages import Act, Event, Hello, WorldFrame

RUN = "test-1-abc"
ROOMS = ("protocol.envelope", "protocol.rf", "protocol.control", "protocol.ticks", "protocol.acts", "protocol.trace")
ROOT = Path(__file__).resolve().parents[2]


def produced_event_kinds() -> dict[str, str]:
    """Every event kind written as a literal in the code, with one place it is written."""
    found: dict[str, str] = {}
    for where in ("protocol", "world_service", "coop_actors", "benchmarks", "tests"):
        for path in sorted((ROOT / where).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(), str(path))):
                if not isinstance(node, ast.Call):
                    continue
                func = node.func.attr if isinstance(node.func, ast.Attribute) else getattr(node.func, "id", "")
                args: list[ast.expr] = []
                if func == "Event":
                    args = [k.value for k in node.keywords if k.arg == "kind"]
                elif func == "event":  # a brain's ctx.event(kind, ...)
                    args = node.args[:1]
                elif func == "end_task":  # a brain's end_task(ctx, kind, ...)
                    args = node.args[1:2]
                for a in args:
                    values = [a.body, a.orelse] if isinstance(a, ast.IfExp) else [a]
                    for v in values:
                        if isinstance(v, ast.Constant) and isinstance(v.value, str):
                            found.setdefault(v.value, f"{path.relative_to(ROOT)}:{v.lineno}")
    return found


def env(sender: str = "r3") -> dict[str, Any]:
    return {"run": RUN, "sender": sender, "inc": 1, "seq": 0, "tick": 1}


def test_the_face_exports_every_name_of_every_room_exactly_once() -> None:
    names = [n for room in ROOMS for n in importlib.import_module(room).__all__]
    assert len(names) == len(set(names))
    assert set(messages.__all__) == {*names, "CreatureKind", "EventKind"}
    for room in ROOMS:
        module = importlib.import_module(room)
        assert all(getattr(messages, n) is getattr(module, n) for n in module.__all__)


def test_the_kind_tuples_are_the_literals_they_are_read_from() -> None:
    assert CREATURE_KINDS == get_args(messages.CreatureKind) == ("beacon", "retriever", "wanderer")
    assert get_args(messages.EventKind) == EVENT_KINDS
    assert len(EVENT_KINDS) == len(set(EVENT_KINDS))


def test_every_event_kind_the_code_writes_is_in_the_set_and_every_kind_in_the_set_is_written_or_retired() -> None:
    produced = produced_event_kinds()
    unknown = {k: where for k, where in produced.items() if k not in EVENT_KINDS}
    assert not unknown, f"event kinds missing from EventKind: {unknown}"
    assert set(EVENT_KINDS) - set(produced) == RETIRED_EVENT_KINDS
    assert RETIRED_EVENT_KINDS.isdisjoint(produced)


@pytest.mark.parametrize("kind", EVENT_KINDS)
def test_every_event_kind_survives_a_round_trip_in_an_act(kind: str) -> None:
    act = Act(**env(), events=[Event(tick=1, kind=cast(Any, kind), creature="r3")])
    assert act_codec.decode(encode(act), RUN) == act


def test_an_event_of_an_unknown_kind_is_rejected_with_its_value_and_path() -> None:
    data = encode({"type": "act", **env(), "events": [{"tick": 1, "kind": "exploded", "creature": "r3"}]})
    with pytest.raises(DecodeError) as err:
        act_codec.decode(data, RUN)
    assert err.value.reason == "malformed"
    assert str(err.value) == "act: Invalid enum value 'exploded' - at `$.events[0].kind`"


def test_an_event_of_an_unknown_kind_in_a_world_frame_is_rejected_too() -> None:
    frame = {"type": "frame", **env("world"), "radius": 100, "events": [{"tick": 1, "kind": "boom", "creature": "r3"}]}
    with pytest.raises(DecodeError, match=r"Invalid enum value 'boom' - at `\$\.events\[0\]\.kind`"):
        trace_codec.decode(encode(frame), RUN)
    ok = WorldFrame(**env("world"), radius=100, events=[Event(tick=1, kind="died", creature="r3")])
    assert trace_codec.decode(encode(ok), RUN) == ok


def test_a_hello_from_an_unknown_kind_of_creature_is_rejected() -> None:
    with pytest.raises(DecodeError) as err:
        act_codec.decode(encode({"type": "hello", **env(), "kind": "dragon"}), RUN)
    assert str(err.value) == "act: Invalid enum value 'dragon' - at `$.kind`"
    assert act_codec.decode(encode(Hello(**env(), kind="beacon", pid=7)), RUN) == Hello(**env(), kind="beacon", pid=7)
