"""Typed views of a trace's messages, each decoding only the channels and fields its question needs."""

from __future__ import annotations

from collections.abc import Iterator
from functools import cache
from typing import Any

import msgspec
from msgspec import Struct

from coop_actors.trace.channels import RF_TYPES, SCENE_TOPIC, TOPIC_TYPES, tick_of_time
from coop_actors.trace.reader import TraceReader
from coop_actors.trace.stats import TraceStats
from protocol.faults import FaultPlan
from protocol.messages import Act, Counters, Observation, RfMsg, RunEnd, WorldFrame

__all__ = [
    "RF_TOPICS",
    "ActCounters",
    "ActPlan",
    "EventLite",
    "FaultsLite",
    "ItemLite",
    "RunMeta",
    "acts",
    "acts_of",
    "fault_messages",
    "frames",
    "msg_id",
    "observations_with_commands",
    "rf_messages",
    "run_meta",
    "scan_stats",
]

RF_TOPICS = [t for t, c in TOPIC_TYPES.items() if c in RF_TYPES]


# Readers decode into these plain mirrors of the wire types: the wire's name patterns cost a regex per string.

ItemLite = tuple[tuple[str, int, int], str, int, list[int], str]  # (msg id, kind, sent tick, due, cause)


class FaultsLite(Struct):
    """A FaultDecisions message as plain values."""

    sender: str
    inc: int
    tick: int
    receiver: str
    items: list[ItemLite] = []


class EventLite(Struct, omit_defaults=True):
    """An Event as plain values."""

    tick: int
    kind: str
    creature: str
    object: str | None = None
    helper: str | None = None
    by: str | None = None
    hops: int | None = None
    reason: str | None = None
    other: str | None = None
    x: int | None = None
    y: int | None = None


class ActPlan(Struct):
    """The parts of an act that say what a creature was doing."""

    sender: str
    inc: int
    tick: int
    plan: str = ""
    events: list[EventLite] = []


class ActCounters(Struct):
    """The parts of an act that carry its counters."""

    sender: str
    inc: int
    tick: int
    counters: Counters = Counters()


class RunMeta(Struct):
    """The `run` metadata record, decoded."""

    run_id: str = ""
    seed: int = 0
    scenario: str = ""
    scenario_data: dict[str, Any] = {}
    live_faults: dict[str, Any] | None = None  # the plan as an operator changed it live, if one did
    realtime_hz: float = 0.0  # a wall-clock run's rate (0: lockstep)

    @property
    def faults(self) -> FaultPlan:
        """The run's fault plan: the last one an operator set (a change only reaches forward), or the scenario's."""
        data = self.live_faults if self.live_faults is not None else self.scenario_data.get("faults", {})
        return msgspec.convert(data, FaultPlan)

    @property
    def creatures(self) -> list[dict[str, Any]]:
        return list(self.scenario_data.get("creatures", []))


def msg_id(m: Any) -> str:
    """The id of a message: sender.inc.seq."""
    return f"{m.sender}.{m.inc}.{m.seq}"


@cache
def _dec(cls: Any) -> msgspec.json.Decoder[Any]:
    return msgspec.json.Decoder(cls)


def run_meta(reader: TraceReader) -> RunMeta:
    """The run's id, seed and scenario as the recorder wrote them."""
    meta = reader.metadata("run")
    if meta is None:
        return RunMeta()
    try:
        data = msgspec.json.decode(meta.get("scenario_json", "{}"))
    except msgspec.DecodeError:
        data = {}
    try:
        seed = int(meta.get("seed", "0"))
    except ValueError:
        seed = 0
    live: dict[str, Any] | None = None
    stats = reader.metadata("stats") or {}
    if stats.get("live_faults"):
        try:
            live = msgspec.json.decode(stats["live_faults"])
        except msgspec.DecodeError:
            live = None
    scenario_data = data if isinstance(data, dict) else {}
    try:
        hz = max(0.0, float(meta.get("realtime_hz", "0")))
    except ValueError:
        hz = 0.0
    return RunMeta(meta.get("run_id", ""), seed, meta.get("scenario", ""), scenario_data, live, hz)


def _decode(cls: Any, data: bytes) -> Any:
    try:
        return _dec(cls).decode(data)
    except msgspec.DecodeError:
        return None  # a damaged record is skipped, never fatal


def rf_messages(reader: TraceReader, ticks: tuple[int, int] | None = None) -> Iterator[tuple[int, RfMsg]]:
    """(log_time, message) of every RF message."""
    for _topic, t, data in reader.messages(RF_TOPICS, ticks):
        m = _decode(RfMsg, data)
        if m is not None:
            yield t, m


def fault_messages(reader: TraceReader, ticks: tuple[int, int] | None = None) -> Iterator[tuple[int, FaultsLite]]:
    """(log_time, decisions) of every receiver's injector decisions."""
    for _topic, t, data in reader.messages(["/trace/faults"], ticks):
        m = _decode(FaultsLite, data)
        if m is not None:
            yield t, m


def frames(reader: TraceReader, ticks: tuple[int, int] | None = None) -> Iterator[tuple[int, WorldFrame]]:
    """(log_time, frame) of every world frame."""
    for _topic, t, data in reader.messages(["/world/frame"], ticks):
        m = _decode(WorldFrame, data)
        if m is not None:
            yield t, m


def acts(
    reader: TraceReader, cls: Any = ActPlan, ticks: tuple[int, int] | None = None, reverse: bool = False
) -> Iterator[tuple[int, Any]]:
    """(log_time, act) of every act, decoded as cls (ActPlan, ActCounters or Act)."""
    for _topic, t, data in reader.messages(["/act/act"], ticks, reverse=reverse):
        m = _decode(cls, data)
        if m is not None:
            yield t, m


def acts_of(reader: TraceReader, creature: str, ticks: tuple[int, int] | None = None) -> Iterator[tuple[int, Act]]:
    """(log_time, act) of one creature's acts, decoding nothing else."""
    needle = b'"sender":"' + creature.encode() + b'"'
    for _topic, t, data in reader.messages(["/act/act"], ticks):
        if needle in data:
            m = _decode(Act, data)
            if m is not None:
                yield t, m


class _TickWithObservations(Struct):
    """A tick as traces recorded it before observations had keys of their own: every creature's, inside."""

    obs: dict[str, Observation] = {}


def observations_with_commands(
    reader: TraceReader,
    ticks: tuple[int, int] | None = None,
) -> Iterator[tuple[int, Observation]]:
    """Observations that carry operator commands (the only place commands reach the bus).

    Each is on the observation channel; a trace recorded before observations had keys of
    their own holds them inside its ticks, and they are read from there.
    """
    for topic, t, data in reader.messages(["/world/tick", "/world/obs"], ticks):
        if b'"commands":' not in data:
            continue
        if topic == "/world/obs":
            m = _decode(Observation, data)
            if m is not None:
                yield t, m
            continue
        tick = _decode(_TickWithObservations, data)
        for o in tick.obs.values() if tick is not None else ():
            if o.commands:
                yield t, o


_SENDER = b'"sender":"'


def scan_stats(reader: TraceReader) -> TraceStats:
    """Counts by one pass over the messages, for a file whose writer did not finish."""
    st = TraceStats()
    raw: dict[tuple[str, bytes], int] = {}
    tally: dict[tuple[str, str, str, str], int] = {}
    topics = [t for t in reader.topics() if t != SCENE_TOPIC]
    for topic, t, data in reader.messages(topics):
        i = data.find(_SENDER)
        j = data.find(b'"', i + 10) if i >= 0 else -1
        key = (topic, data[i + 10 : j] if j > 0 else b"?")
        raw[key] = raw.get(key, 0) + 1
        if topic == "/trace/faults":
            fd = _decode(FaultsLite, data)
            if fd is not None:
                r = fd.receiver
                for (sender, _inc, _seq), kind, _sent, _due, cause in fd.items:
                    k = (sender, r, kind, cause)
                    tally[k] = tally.get(k, 0) + 1
        elif topic == "/world/frame":
            st.add_frame(tick_of_time(t))
        elif topic == "/world/run_end":
            end = _decode(RunEnd, data)
            if end is not None:
                st.outcome = end.outcome
    st.add_tally(tally)
    for (topic, sender), n in raw.items():
        per = st.counts.setdefault(topic, {})
        name = sender.decode(errors="replace")
        per[name] = per.get(name, 0) + n
        st.messages += n
    return st
