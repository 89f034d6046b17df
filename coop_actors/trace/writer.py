"""Writes a trace: the mcap library's Writer, one JSON channel per message kind, chunks grouped by topic family."""

# Messages are buffered per chunk group and written as whole chunks, so a reader of faults or RF skips the chunks
# of acts, ticks and scenes, and a killed writer leaves only complete chunks behind it.

from __future__ import annotations

import time
from typing import IO, Any

import msgspec
from mcap.writer import CompressionType, Writer

from coop_actors.trace.channels import (
    FLUSH_MARK,
    SCENE_TOPIC,
    TOPIC_TYPES,
    group_of,
    log_time,
    schema_bytes,
    topic_of,
)
from coop_actors.trace.foxglove import SCENE_SCHEMA_NAME, SCENE_UPDATE_SCHEMA, SceneBuilder
from coop_actors.trace.stats import TraceStats
from protocol.messages import Msg, WorldFrame

__all__ = ["CHUNK_SIZE", "FLUSH_S", "PROFILE", "TraceWriter", "best_compression"]

CHUNK_SIZE = 256 * 1024  # small: a killed recorder loses at most one chunk per group
FLUSH_S = 0.25  # and at most this much wall time of any group (the recorder checks every TIMER_S as well)
PROFILE = "coop-trace"
TICK_WINDOW = 4096  # per-tick message counters kept for ticks this far behind the newest


def best_compression() -> CompressionType:
    """zstd if it is installed, else lz4, else none."""
    try:
        import zstandard  # noqa: F401

        return CompressionType.ZSTD
    except ImportError:
        pass
    try:
        import lz4.frame  # noqa: F401

        return CompressionType.LZ4
    except ImportError:
        return CompressionType.NONE


class _Group:
    __slots__ = ("items", "since", "size")

    def __init__(self) -> None:
        self.items: list[tuple[int, int, int, bytes]] = []  # (channel, time, sequence, data)
        self.size = 0
        self.since = 0.0


class TraceWriter:
    """One MCAP trace file being written; `add` each message, `finish` once."""

    def __init__(
        self,
        out: str | IO[bytes],
        scenes: SceneBuilder | None = None,
        chunk_size: int = CHUNK_SIZE,
        compression: CompressionType | None = None,
        flush_s: float = FLUSH_S,
    ) -> None:
        self._own = isinstance(out, str)
        self._stream: IO[bytes] = open(out, "wb") if isinstance(out, str) else out  # noqa: SIM115
        self._w = Writer(
            self._stream, chunk_size=chunk_size, compression=best_compression() if compression is None else compression
        )
        self._w.start(profile=PROFILE)
        self._chunk_size = chunk_size
        self._flush_s = flush_s
        self._scenes = scenes
        self._groups: dict[str, _Group] = {}
        self._per_tick: dict[int, int] = {}
        self._newest = 0
        self.stats = TraceStats()
        self.finished = False
        self.channels: dict[str, int] = {}
        # Every channel up front: the first chunk then names them all, which lets a reader of a cut file skip chunks.
        for topic, cls in TOPIC_TYPES.items():
            sid = self._w.register_schema(cls.__name__, "jsonschema", schema_bytes(cls))
            self.channels[topic] = self._w.register_channel(topic, "json", sid)
        if scenes is not None:
            sid = self._w.register_schema(SCENE_SCHEMA_NAME, "jsonschema", msgspec.json.encode(SCENE_UPDATE_SCHEMA))
            self.channels[SCENE_TOPIC] = self._w.register_channel(SCENE_TOPIC, "json", sid)

    def write_run(self, run_id: str, seed: int, scenario: str, scenario_json: str, **extra: str) -> None:
        """The `run` metadata record: run id, seed, scenario name and the resolved scenario."""
        self._w.add_metadata(
            "run", {"run_id": run_id, "seed": str(seed), "scenario": scenario, "scenario_json": scenario_json, **extra}
        )

    def _time(self, tick: int) -> int:
        n = self._per_tick.get(tick, 0)
        self._per_tick[tick] = n + 1
        if tick > self._newest:
            self._newest = tick
            if len(self._per_tick) > 2 * TICK_WINDOW:
                floor = tick - TICK_WINDOW
                self._per_tick = {t: c for t, c in self._per_tick.items() if t >= floor}
        return log_time(tick, n)

    def add(self, msg: Msg) -> None:
        """Write one message (and the scene of a world frame)."""
        topic = topic_of(msg)
        t = self._time(msg.tick)
        self._put(topic, t, msg.seq, msgspec.json.encode(msg))
        self.stats.add(topic, msg)
        if self._scenes is not None and isinstance(msg, WorldFrame):
            self._put(SCENE_TOPIC, t, msg.seq, msgspec.json.encode(self._scenes.scene(msg, t)))

    def add_raw(self, topic: str, tick: int, seq: int, data: bytes) -> None:
        """Write already-encoded JSON on a topic (the benchmark's fast path); counted under sender '?'."""
        self._put(topic, self._time(tick), seq, data)
        self.stats.count(topic, "?")

    def _put(self, topic: str, t: int, seq: int, data: bytes) -> None:
        name = group_of(topic)
        g = self._groups.get(name)
        if g is None:
            g = self._groups[name] = _Group()
        if not g.items:
            g.since = time.monotonic()
        g.items.append((self.channels[topic], t, seq, data))
        g.size += len(data) + 31  # record overhead: opcode, length, channel, sequence, two times
        if g.size >= self._chunk_size:
            self._emit(g)

    def _emit(self, g: _Group) -> None:
        add = self._w.add_message
        for channel, t, seq, data in g.items:
            add(channel, log_time=t, data=data, publish_time=t, sequence=seq)
        g.items, g.size = [], 0
        self._w.flush()  # type: ignore[no-untyped-call]  # closes the chunk: this chunk holds one group only

    def flush(self, older_than_s: float = 0.0) -> None:
        """Write out every group whose oldest buffered message is older than older_than_s."""
        now = time.monotonic()
        for g in self._groups.values():
            if g.items and now - g.since >= older_than_s:
                self._emit(g)

    def flush_due(self) -> None:
        """When any group has waited the flush interval, write out every group and mark the newest tick.

        All groups at once, then the mark: a file cut after it holds every message of the ticks before the
        mark on every channel, which is what a reader of a cut file takes as whole (``TraceReader.cut_at``).
        """
        now = time.monotonic()
        if not any(g.items and now - g.since >= self._flush_s for g in self._groups.values()):
            return
        self.flush()
        self._w.add_metadata(FLUSH_MARK, {"tick": str(self._newest)})
        self._w.flush()  # type: ignore[no-untyped-call]  # the mark reaches the file now, not at the next chunk

    def finish(self, **extra: Any) -> None:
        """Write the remaining chunks, the `stats` metadata, the summary and footer; close an owned file."""
        if self.finished:
            return
        self.finished = True
        self.flush()
        meta = {"stats": self.stats.encode(), **{k: str(v) for k, v in extra.items()}}
        self._w.add_metadata("stats", meta)
        self._w.finish()  # type: ignore[no-untyped-call]
        if self._own:
            self._stream.close()
        else:
            self._stream.flush()
