"""A trace cut anywhere (a SIGKILLed recorder) is read up to the last tick it holds whole, on every channel."""

from __future__ import annotations

from pathlib import Path

import msgspec
from helpers.synthetic import SynthOptions, synthetic_traffic

from coop_actors.trace.reader import TraceReader
from coop_actors.trace.writer import TraceWriter
from protocol.messages import WorldFrame


def _write(path: Path) -> int:
    """A synthetic run's trace, flushed (and marked) after every frame as a slow recorder would; its ticks."""
    opts = SynthOptions(run_id="cut-1-000001", ticks=60, wanderers=3, retrievers=2, beacons=1)
    w = TraceWriter(str(path), flush_s=0.0)
    w.write_run(opts.run_id, opts.seed, "synthetic", "{}")
    for _target, msg in synthetic_traffic(opts):
        w.add(msg)
        if isinstance(msg, WorldFrame):
            w.flush_due()
    w.finish()
    return opts.ticks


def _ticks(r: TraceReader, topic: str) -> list[int]:
    return [msgspec.json.decode(d)["tick"] for _t, _x, d in r.messages([topic])]


def test_a_trace_cut_at_any_byte_reads_whole_ticks_only_and_never_past_its_cut(tmp_path: Path) -> None:
    whole = tmp_path / "whole.mcap"
    ticks = _write(whole)
    data = whole.read_bytes()
    with TraceReader(str(whole)) as r:
        assert r.cut_at is None and _ticks(r, "/world/frame") == list(range(1, ticks + 1))
    cuts: list[int] = []
    for size in range(len(data) // 20, len(data) - 200, len(data) // 40):
        cut_file = tmp_path / f"cut{size}.mcap"
        cut_file.write_bytes(data[:size])
        with TraceReader(str(cut_file)) as r:
            cut = r.cut_at
            assert cut is not None
            frames, acts = _ticks(r, "/world/frame"), set(_ticks(r, "/act/act"))
            rf = _ticks(r, "/rf/chirp")
        assert frames == list(range(1, cut + 1)), size  # every whole tick's frame, in order, and no more
        assert acts == set(range(1, cut + 1)) or (cut < 1 and not acts), size
        assert all(t <= cut for t in rf)
        cuts.append(cut)
    assert cuts == sorted(cuts) and cuts[-1] > ticks // 2  # a longer file is whole further
