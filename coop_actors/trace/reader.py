"""Reads a trace fast: the summary through mcap's reader, messages by a lean pass over the chunks that hold them."""

# mcap's own message iterator parses each record field by field in Python (about 6 us a message); this reader
# asks mcap for the summary and metadata, then slices message records out of each decompressed chunk itself.
# A file without a summary (its recorder was killed) is scanned record by record up to the last complete one.

from __future__ import annotations

import io
import mmap
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from functools import cache
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Channel, Metadata, Schema

from coop_actors.trace.channels import FLUSH_MARK, SETTLE_TICKS, TICK_NS, group_of, tick_of_time
from coop_actors.trace.stats import TraceStats
from protocol.errors import CoopError

__all__ = ["ChunkRef", "TraceError", "TraceReader"]

MAGIC = b"\x89MCAP0\r\n"
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
_OP_CHUNK, _OP_MESSAGE_INDEX, _OP_METADATA, _OP_DATA_END = 0x06, 0x07, 0x0C, 0x0F
_REC = struct.Struct("<BQ")
_REC_CH = struct.Struct("<BQH")
_U64 = struct.Struct("<Q")
_CHUNK_HEAD = struct.Struct("<QQQII")  # start, end, uncompressed size, crc, compression length


class TraceError(CoopError):
    """A trace file that cannot be read at all."""


@dataclass(slots=True)
class ChunkRef:
    """Where one chunk's record starts, its length, its time span and the channels it holds (None: unknown)."""

    offset: int
    length: int
    start: int
    end: int
    channels: set[int] | None


@dataclass(slots=True)
class _Layout:
    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    chunks: list[ChunkRef] = field(default_factory=list)
    counts: dict[int, int] | None = None  # per channel, from the summary's statistics
    complete: bool = False
    end: int = 0  # offset after the last complete record


@cache
def _zstd() -> Any:
    import zstandard

    return zstandard.ZstdDecompressor()


def _decompress(compression: str, data: bytes | memoryview, size: int) -> bytes:
    if compression == "zstd":
        return bytes(_zstd().decompress(data, max_output_size=size))
    if compression == "lz4":
        import lz4.frame

        return bytes(lz4.frame.decompress(data))
    if compression == "":
        return bytes(data)
    raise TraceError(f"chunk compression {compression!r} is not supported")


def _record_stream(body: bytes | memoryview) -> ReadDataStream:
    return ReadDataStream(io.BytesIO(bytes(body)))


class TraceReader:
    """One trace file, memory-mapped; messages come out as (topic, log_time, JSON bytes)."""

    def __init__(self, path: str) -> None:
        self.path = path
        try:
            self._file = open(path, "rb")  # noqa: SIM115
        except OSError as exc:
            raise TraceError(f"cannot open trace {path!r}: {exc.strerror}") from None
        try:
            self._map = mmap.mmap(self._file.fileno(), 0, access=mmap.ACCESS_READ)
        except ValueError:
            self._file.close()
            raise TraceError(f"trace {path!r} is empty") from None
        if self._map[:8] != MAGIC:
            self.close()
            raise TraceError(f"{path!r} is not an MCAP file")
        self._layout = self._from_summary() or self._scan()
        self._cut: int | None = None

    def close(self) -> None:
        self._map.close()
        self._file.close()

    def __enter__(self) -> TraceReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ layout

    def _from_summary(self) -> _Layout | None:
        """The layout from the summary section, or None when the file has no (readable) summary."""
        self._file.seek(0)
        try:
            reader = make_reader(self._file)
            summary = reader.get_summary()
            if summary is None or (not summary.chunk_indexes and summary.statistics is None):
                return None
            meta = list(reader.iter_metadata())
        except Exception:  # any damage to the summary or footer: fall back to scanning the records
            return None
        lay = _Layout(channels=dict(summary.channels), schemas=dict(summary.schemas), metadata=meta, complete=True)
        for ci in summary.chunk_indexes:
            chans = set(ci.message_index_offsets) if ci.message_index_offsets else None
            lay.chunks.append(
                ChunkRef(ci.chunk_start_offset, ci.chunk_length, ci.message_start_time, ci.message_end_time, chans)
            )
        lay.chunks.sort(key=lambda c: c.offset)
        if summary.statistics is not None:
            lay.counts = dict(summary.statistics.channel_message_counts)
        lay.end = len(self._map)
        return lay

    def _scan(self) -> _Layout:
        """Walk the records from the start, stopping at the first one the file does not hold whole."""
        lay = _Layout()
        buf, n, off = self._map, len(self._map), 8
        current: ChunkRef | None = None
        while off + 9 <= n:
            op, length = _REC.unpack_from(buf, off)
            body, nxt = off + 9, off + 9 + length
            if nxt > n:
                break
            if op == _OP_CHUNK:
                start, end = _U64.unpack_from(buf, body)[0], _U64.unpack_from(buf, body + 8)[0]
                current = ChunkRef(off, 9 + length, start, end, None)
                lay.chunks.append(current)
            elif op == _OP_MESSAGE_INDEX and current is not None:
                if current.channels is None:
                    current.channels = set()
                current.channels.add(struct.unpack_from("<H", buf, body)[0])
            elif op in (_OP_SCHEMA, _OP_CHANNEL, _OP_METADATA):
                self._harvest(lay, op, buf[body:nxt])
            elif op == _OP_FOOTER:
                lay.end = nxt
                break
            lay.end = nxt
            off = nxt
        # A chunk whose message indexes were cut off may hold any channel: leave it unknown.
        if lay.chunks and lay.end < len(self._map):
            lay.chunks[-1].channels = None
        return lay

    @staticmethod
    def _harvest(lay: _Layout, op: int, body: bytes | memoryview) -> None:
        stream = _record_stream(body)
        if op == _OP_SCHEMA:
            s = Schema.read(stream)
            lay.schemas[s.id] = s
        elif op == _OP_CHANNEL:
            c = Channel.read(stream)
            lay.channels[c.id] = c
        else:
            lay.metadata.append(Metadata.read(stream))

    # ------------------------------------------------------------------ what the file says about itself

    @property
    def complete(self) -> bool:
        """True when the file has its summary and footer (its writer finished)."""
        return self._layout.complete

    @property
    def cut_at(self) -> int | None:
        """The last tick a cut file holds whole on every channel (None: the file is complete; -1: no tick).

        Every message view of a cut file stops there, so nothing a query or checker says comes of the cut.
        """
        if self._layout.complete:
            return None
        if self._cut is None:
            self._cut = self._whole_through()
        return self._cut

    def _whole_through(self) -> int:
        mark = self.metadata(FLUSH_MARK)
        if mark is not None:
            return max(-1, int(mark["tick"]) - SETTLE_TICKS)
        # Before its first flush mark (or written before marks were): the last tick every chunk group reached.
        self._ensure_channels()
        last: dict[str, int] = {}
        for ref in self._layout.chunks:
            for cid in ref.channels or ():
                ch = self._layout.channels.get(cid)
                if ch is not None:
                    g = group_of(ch.topic)
                    last[g] = max(last.get(g, -1), tick_of_time(ref.end))
        return max(-1, min(last.values(), default=-1) - SETTLE_TICKS)

    @property
    def readable_bytes(self) -> int:
        return self._layout.end

    @property
    def size(self) -> int:
        return len(self._map)

    @property
    def chunks(self) -> list[ChunkRef]:
        return self._layout.chunks

    def topics(self) -> dict[str, int]:
        """Topic -> channel id, for every channel known so far."""
        self._ensure_channels()
        return {c.topic: cid for cid, c in self._layout.channels.items()}

    def schema_of(self, topic: str) -> Schema | None:
        self._ensure_channels()
        for c in self._layout.channels.values():
            if c.topic == topic:
                return self._layout.schemas.get(c.schema_id)
        return None

    def metadata(self, name: str) -> dict[str, str] | None:
        """The newest metadata record of that name."""
        found = None
        for m in self._layout.metadata:
            if m.name == name:
                found = m.metadata
        return found

    def stats(self) -> TraceStats | None:
        """The writer's own counts (written by finish), when the file has them."""
        meta = self.metadata("stats")
        return TraceStats.decode(meta["stats"]) if meta and "stats" in meta else None

    def channel_counts(self) -> dict[str, int] | None:
        """Messages per topic from the summary's statistics (None for a cut file)."""
        if self._layout.counts is None:
            return None
        chans = self._layout.channels
        return {chans[cid].topic: n for cid, n in self._layout.counts.items() if cid in chans}

    def _ensure_channels(self) -> None:
        # In a cut file the channel records sit inside the first chunks.
        if self._layout.channels or not self._layout.chunks:
            return
        for ref in self._layout.chunks[:4]:
            for _ in self._chunk_messages(ref, None):
                pass
            if self._layout.channels:
                return

    # ------------------------------------------------------------------ messages

    def messages(
        self,
        topics: Iterable[str] | None = None,
        ticks: tuple[int, int] | None = None,
        reverse: bool = False,
    ) -> Iterator[tuple[str, int, bytes]]:
        """(topic, log_time, data) of every message on topics (all if None) within ticks, in file order."""
        self._ensure_channels()
        cut = self.cut_at
        if cut is not None:
            ticks = (ticks[0] if ticks else 0, min(ticks[1], cut) if ticks else cut)
            if ticks[1] < ticks[0]:
                return
        chans = self._layout.channels
        wanted = None if topics is None else {cid for cid, c in chans.items() if c.topic in set(topics)}
        lo = hi = None
        if ticks is not None:
            lo, hi = ticks[0] * TICK_NS, (ticks[1] + 1) * TICK_NS
        refs = self._layout.chunks[::-1] if reverse else self._layout.chunks
        for ref in refs:
            if wanted is not None and ref.channels is not None and not (ref.channels & wanted):
                continue
            if lo is not None and hi is not None and (ref.end < lo or ref.start >= hi):
                continue
            batch = self._chunk_messages(ref, wanted)
            if lo is not None and hi is not None:
                batch = [(cid, t, d) for cid, t, d in batch if lo <= t < hi]
            if reverse:
                batch = batch[::-1]
            for cid, t, data in batch:
                ch = chans.get(cid)
                if ch is not None:
                    yield ch.topic, t, data

    def _chunk_messages(self, ref: ChunkRef, wanted: set[int] | None) -> list[tuple[int, int, bytes]]:
        buf = self._map
        body = ref.offset + 9
        _start, _end, size, _crc, clen = _CHUNK_HEAD.unpack_from(buf, body)
        p = body + _CHUNK_HEAD.size
        compression = bytes(buf[p : p + clen]).decode()
        p += clen
        (dlen,) = _U64.unpack_from(buf, p)
        p += 8
        raw = _decompress(compression, memoryview(buf)[p : p + dlen], size)
        return self._records(raw, wanted)

    def _records(self, raw: bytes, wanted: set[int] | None) -> list[tuple[int, int, bytes]]:
        out: list[tuple[int, int, bytes]] = []
        append, unpack, unpack_t = out.append, _REC_CH.unpack_from, _U64.unpack_from
        off, n = 0, len(raw)
        while off + 11 <= n:
            op, length, cid = unpack(raw, off)
            body = off + 9
            nxt = body + length
            if op == _OP_MESSAGE:
                if wanted is None or cid in wanted:
                    append((cid, unpack_t(raw, body + 6)[0], raw[body + 22 : nxt]))
            elif op in (_OP_SCHEMA, _OP_CHANNEL):
                self._harvest(self._layout, op, raw[body:nxt])
            off = nxt
        return out

    def first_message(self, topic: str) -> tuple[int, bytes] | None:
        """The first (log_time, data) on a topic in file order."""
        for _topic, t, data in self.messages([topic]):
            return t, data
        return None

    def info(self) -> dict[str, Any]:
        """File-level facts: size, completeness, chunks."""
        return {
            "path": self.path,
            "bytes": self.size,
            "complete": self.complete,
            "chunks": len(self.chunks),
            "readable_bytes": self.readable_bytes,
            "cut_at": self.cut_at,
        }
