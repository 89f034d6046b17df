"""A live run in Foxglove: the trace's scene channel, and its other live channels, on foxglove-sdk's WebSocket server.

The bridge taps the view's own subscriptions (trace and process control): each sample goes to the
feed first, as without the bridge, and then to Foxglove as the trace records it, on the topic, schema
and encoding the MCAP writer uses. It runs on the loop, where the hand-off's flush delivers samples,
never in a Zenoh thread; logging on a channel only queues the message for the server's own threads,
which drop the oldest for a slow client. A scene is built only while a client subscribes to it, and a
message the feed does not keep is decoded a second time only while a client subscribes to its channel.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, get_args

import msgspec
import structlog

from coop_actors.trace.channels import SCENE_TOPIC, TOPIC_TYPES, decode_key, log_time, schema_bytes, topic_of
from coop_actors.trace.foxglove import SCENE_SCHEMA_NAME, SCENE_UPDATE_SCHEMA, SceneBuilder
from coop_actors.view.live import LiveFeed
from coop_actors.view.scene import Member
from protocol.errors import CoopError, DecodeError, ScenarioError
from protocol.messages import Msg, ProcMsg, TraceMsg, WorldFrame

if TYPE_CHECKING:
    from foxglove.websocket import WebSocketServer

__all__ = [
    "INSTALL_HINT",
    "LIVE_TOPICS",
    "ChannelSpec",
    "FoxgloveBridge",
    "Sink",
    "channel_specs",
    "require_foxglove",
    "scene_builder",
]

log = structlog.get_logger("coop.view")

INSTALL_HINT = "pip install 'creature-coop[foxglove]' (or pip install foxglove-sdk)"
SERVER_NAME = "coop view"
# What the view's subscriptions (trace/** and ctl/proc) can carry: their trace topics, and no others.
LIVE_TYPES: tuple[type[Any], ...] = (*get_args(TraceMsg), *get_args(ProcMsg))
LIVE_TOPICS: tuple[str, ...] = tuple(topic for topic, cls in TOPIC_TYPES.items() if cls in LIVE_TYPES)


class Sink(Protocol):
    """What the bridge asks of a channel: whether anybody listens, and to log one encoded message."""

    def has_sinks(self) -> bool: ...

    def log(self, msg: bytes, *, log_time: int | None = None) -> None: ...


@dataclass(frozen=True, slots=True)
class ChannelSpec:
    """One channel as the MCAP writer registers it."""

    topic: str
    schema_name: str
    schema: bytes
    message_encoding: str = "json"
    schema_encoding: str = "jsonschema"


def channel_specs() -> list[ChannelSpec]:
    """The scene channel and the live topics' channels, with the MCAP writer's names, schemas and encodings."""
    specs = [ChannelSpec(SCENE_TOPIC, SCENE_SCHEMA_NAME, msgspec.json.encode(SCENE_UPDATE_SCHEMA))]
    specs.extend(ChannelSpec(t, TOPIC_TYPES[t].__name__, schema_bytes(TOPIC_TYPES[t])) for t in LIVE_TOPICS)
    return specs


def scene_builder(members: Mapping[str, Member]) -> SceneBuilder:
    """The trace's scene builder, told each creature's kind and arm as the view knows them (its --scenario)."""
    return SceneBuilder({n: m.kind for n, m in members.items()}, {n: m.arm_length for n, m in members.items()})


def require_foxglove() -> None:
    """Nothing if foxglove-sdk can be imported; else a ScenarioError (exit 2) saying how to install it."""
    try:
        import foxglove  # noqa: F401
    except ImportError:
        raise ScenarioError(f"--foxglove needs the foxglove-sdk package: {INSTALL_HINT}") from None


class FoxgloveBridge:
    """Logs what a live feed takes in on Foxglove channels: each world frame's scene, and the live trace messages."""

    def __init__(
        self, channels: Mapping[str, Sink], server: WebSocketServer | None = None, url: str = "", context: object = None
    ) -> None:
        self.channels = dict(channels)
        self.scene = self.channels[SCENE_TOPIC]
        self.others = [ch for topic, ch in self.channels.items() if topic != SCENE_TOPIC]
        self.server = server
        self.context = context  # held while the bridge lives: a context let go takes its channels off the server
        self.url = url
        self.builder = SceneBuilder()
        self.runs = 0
        self.logged: dict[str, int] = {}

    @classmethod
    def start(cls, host: str, port: int) -> FoxgloveBridge:
        """A bridge with its own server on host:port (0: any free port), every channel advertised from the start."""
        require_foxglove()
        from foxglove import Channel, Context, Schema, start_server

        context = Context()  # the bridge's own: the SDK's global one would also feed any other sink in the process
        channels = {
            s.topic: Channel(
                s.topic,
                schema=Schema(name=s.schema_name, encoding=s.schema_encoding, data=s.schema),
                message_encoding=s.message_encoding,
                context=context,
            )
            for s in channel_specs()
        }
        try:
            server = start_server(name=SERVER_NAME, host=host, port=port, context=context)
        except RuntimeError as exc:  # the SDK's error for a port in use or a bad address
            raise CoopError(f"cannot serve Foxglove on {host}:{port}: {exc}") from None
        url = f"ws://{'[' + host + ']' if ':' in host else host}:{server.port}"
        log.info("foxglove_ready", url=url, channels=sorted(channels))
        return cls(channels, server, url, context)

    def attach(self, feed: LiveFeed) -> Callable[[str, bytes], None]:
        """The handler for feed's subscriptions: the feed takes each sample first, then Foxglove what it made of it."""
        self.builder = scene_builder(feed.members)
        if self.runs and self.server is not None:
            self.server.clear_session()  # the next run's ticks start from 0 again: clients drop what they hold
        self.runs += 1

        def on_raw(key: str, data: bytes) -> None:
            before = feed.frame
            feed.on_raw(key, data)
            if feed.frame is not None and feed.frame is not before:
                self.frame(feed.frame)  # the frame the feed has just decoded: no second decode
            elif any(ch.has_sinks() for ch in self.others):
                self._decoded(feed, key, data)

        return on_raw

    def frame(self, f: WorldFrame) -> None:
        """Log one world frame, and its scene, each for whoever subscribes to it."""
        t = log_time(f.tick, 0)
        self.put(f)
        if self.scene.has_sinks():
            self.scene.log(msgspec.json.encode(self.builder.scene(f, t)), log_time=t)
            self._count(SCENE_TOPIC)

    def put(self, msg: Msg) -> None:
        """Log one message on its trace topic's channel, as the trace writes it, if a client subscribes to it."""
        topic = topic_of(msg)
        ch = self.channels.get(topic)
        if ch is not None and ch.has_sinks():
            ch.log(msgspec.json.encode(msg), log_time=log_time(msg.tick, 0))
            self._count(topic)

    def _decoded(self, feed: LiveFeed, key: str, data: bytes) -> None:
        try:
            msg = decode_key(feed.keys, key, data)
        except DecodeError:
            return  # the feed has counted and logged it already
        if msg is not None:
            self.put(msg)

    def _count(self, topic: str) -> None:
        self.logged[topic] = self.logged.get(topic, 0) + 1

    def close(self) -> None:
        """Stop the server (its clients are disconnected) and log what was sent."""
        if self.server is not None:
            self.server.stop()
            self.server = None
            log.info("foxglove_stopped", url=self.url, runs=self.runs, logged=self.logged)
