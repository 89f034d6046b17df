"""Where a process's CPU goes: each source file is one kind of work, and the split adds up to the CPU used."""

from __future__ import annotations

from coop_actors.sampling import KINDS, kind_of, split


def test_each_file_is_the_kind_of_work_its_package_does() -> None:
    assert kind_of("/x/coop_actors/behaviours/brain.py") == "work"
    assert kind_of("/x/world_service/physics.py") == "work"
    assert kind_of("/x/world_service/service.py") == "hand-off and loop"
    assert kind_of("/x/lib/python3.11/asyncio/events.py") == "hand-off and loop"
    assert kind_of("/x/protocol/codec.py") == "codec"
    assert kind_of("/x/protocol/transport/bus.py") == "zenoh calls"
    assert kind_of("/x/site-packages/structlog/_log.py") == "bookkeeping"


def test_a_built_in_is_named_by_what_it_does_or_else_by_its_caller() -> None:
    assert kind_of("<built-in>:Publisher.put@/x/protocol/transport/bus.py") == "zenoh calls"
    assert kind_of("<built-in>:Encoder.encode@/x/protocol/codec.py") == "codec"
    assert kind_of("<built-in>:hypot@/x/world_service/geometry.py") == "work"


def test_the_split_scales_samples_to_the_main_threads_cpu_and_gives_the_rest_to_zenohs_threads() -> None:
    doc = {
        "process_cpu_s": 1.0,
        "main_cpu_s": 0.8,
        "by_file": {"/x/coop_actors/loop.py": 0.3, "/x/protocol/codec.py": 0.1},  # 0.4 s sampled of 0.8 s
    }
    parts = split(doc)
    assert set(parts) == {*KINDS, "zenoh threads"}
    assert round(parts["work"], 6) == 0.6 and round(parts["codec"], 6) == 0.2
    assert round(parts["zenoh threads"], 6) == 0.2 and round(sum(parts.values()), 6) == 1.0
