"""The view's web server: the page, its WebSocket, and a small JSON state for scripts (aiohttp).

Each page gets its own pusher task that sends the newest scene at most `fps` times a second.
A scene is built once per version and shared; a page that reads slowly makes its own pusher's
send wait, and the versions that came meanwhile are skipped, never queued: nothing the browser
does can hold up the feed, let alone the bus.
"""

from __future__ import annotations

import asyncio
import contextlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from urllib.parse import urlsplit

import msgspec
import structlog
from aiohttp import WSCloseCode, WSMsgType, web

from coop_actors.view.controls import MAX_MESSAGE, ControlError, ControlMsg, FollowMsg, SeekMsg, parse_client
from coop_actors.view.legend import legend_doc
from coop_actors.view.sources import ControlStats, Source, Waiting
from protocol.errors import CoopError

__all__ = ["STATE", "STATIC", "ViewState", "make_app"]

log = structlog.get_logger("coop.view")

STATIC = Path(__file__).parent / "static"
LEGEND_DOC = legend_doc()  # the same for every page and every run
IDLE_S = 0.5  # a pusher looks again at least this often (a swapped source, a closed page)


@dataclass(slots=True)
class ViewState:
    """What every page shares: the source it looks at, the counters, the pace."""

    source: Source
    fps: float = 5.0
    generation: int = 0
    stats: ControlStats = field(default_factory=ControlStats)
    pages: int = 0
    scenes_sent: int = 0
    scenes_skipped: int = 0
    swapped: asyncio.Event = field(default_factory=asyncio.Event)
    sockets: set[web.WebSocketResponse] = field(default_factory=set)

    async def close_pages(self) -> None:
        """Tell every open page the view is going (else the server waits for each socket to time out)."""
        for ws in list(self.sockets):
            with contextlib.suppress(ConnectionError, RuntimeError):
                await ws.close(code=WSCloseCode.GOING_AWAY, message=b"the view has stopped")

    def swap(self, source: Source) -> None:
        """Point every page at another source (a run that started, ended or was loaded)."""
        self.source = source
        self.generation += 1
        self.swapped.set()
        self.swapped = asyncio.Event()

    def snapshot(self) -> dict[str, Any]:
        src = self.source
        return {
            "mode": src.mode,
            "run": getattr(src, "run", None) or src.hello().get("run"),
            "version": src.version,
            "pages": self.pages,
            "scenes_sent": self.scenes_sent,
            "scenes_skipped": self.scenes_skipped,
            "controls": {
                "sent": self.stats.sent,
                "rejected": self.stats.rejected,
                "rejected_by": dict(self.stats.rejected_by),
                "refused_by_world": self.stats.refused_by_world,
                "failed": self.stats.failed,
            },
        }


STATE = web.AppKey("state", ViewState)


def _same_origin(request: web.Request) -> bool:
    """A page of another site must not steer a run: its WebSocket carries that site's Origin."""
    origin = request.headers.get("Origin")
    return origin is None or urlsplit(origin).netloc == request.host


async def _send(ws: web.WebSocketResponse, doc: dict[str, Any] | bytes) -> None:
    await ws.send_str((doc if isinstance(doc, bytes) else msgspec.json.encode(doc)).decode())


async def _push(state: ViewState, ws: web.WebSocketResponse) -> None:
    """Send this page the hello of each source, then its newest scene and new events, at most fps a second."""
    loop = asyncio.get_running_loop()
    generation, seen, cursor, next_at = -1, -1, 0, 0.0
    while not ws.closed:
        src = state.source
        if state.generation != generation:
            generation, seen, cursor = state.generation, -1, 0
            await _send(ws, {"type": "hello", "fps": state.fps, "legend": LEGEND_DOC, **src.hello()})
        change = asyncio.ensure_future(src.wait_change(seen, IDLE_S))
        swap = asyncio.ensure_future(state.swapped.wait())
        try:
            await asyncio.wait({change, swap}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            change.cancel()
            swap.cancel()
        if state.generation != generation:
            continue
        delay = next_at - loop.time()
        if delay > 0:
            await asyncio.sleep(delay)  # pacing: at most fps scenes a second; the versions meanwhile are skipped
        scene = src.scene_bytes()
        if scene is None:
            seen = src.version  # nothing to show yet (no frame): wait for the next change, do not spin
        elif scene[0] != seen:
            if seen >= 0:
                state.scenes_skipped += max(0, scene[0] - seen - 1)
            await ws.send_str(scene[1].decode())
            state.scenes_sent += 1
            seen, next_at = scene[0], loop.time() + 1.0 / state.fps
        events, cursor_next = src.events_since(cursor)
        if events:
            await _send(ws, {"type": "events", "from": cursor, "events": events[-2000:]})
        cursor = cursor_next


async def _reply(ws: web.WebSocketResponse, rid: int, ok: bool, message: str) -> None:
    if not ws.closed:
        await _send(ws, {"type": "reply", "id": rid, "ok": ok, "message": message})


async def _handle(state: ViewState, ws: web.WebSocketResponse, text: str) -> None:
    """One message from the page: a control (checked, then sent) or a replay's seek; refusals are counted."""
    rid, op, src = 0, "?", state.source
    try:
        msg = parse_client(text)
        rid = msg.id
        if isinstance(msg, SeekMsg):
            await ws.send_str(src.seek(msg.tick).decode())
            return
        if isinstance(msg, FollowMsg):
            src.follow(id(ws), msg.creature)
            return
        assert isinstance(msg, ControlMsg)
        op = str(msg.control.__struct_config__.tag)
        message = await src.control(msg.control)
    except ControlError as exc:
        state.stats.reject(exc.reason)
        log.warning("view_control_rejected", run=src.hello().get("run"), op=op, reason=exc.reason, error=str(exc))
        await _reply(ws, rid, False, str(exc))
        return
    except CoopError as exc:  # checked and sent, but the world refused it or could not be reached
        state.stats.failed += 1
        log.warning("view_control_failed", run=src.hello().get("run"), op=op, error=str(exc))
        await _reply(ws, rid, False, str(exc))
        return
    await _reply(ws, rid, True, message)


async def _ws(request: web.Request) -> web.WebSocketResponse:
    state: ViewState = request.app[STATE]
    if not _same_origin(request):
        log.warning("view_page_refused", origin=request.headers.get("Origin"), host=request.host)
        raise web.HTTPForbidden(text="this view serves only its own page")
    ws = web.WebSocketResponse(heartbeat=15.0, max_msg_size=4 * MAX_MESSAGE)
    await ws.prepare(request)
    state.pages += 1
    state.sockets.add(ws)
    pusher = asyncio.create_task(_push(state, ws))
    handlers: set[asyncio.Task[None]] = set()
    try:
        async for msg in ws:
            if msg.type == WSMsgType.TEXT:
                # Each control in its own task: a command waiting for the world's answer holds up no seek.
                task = asyncio.create_task(_handle(state, ws, msg.data))
                handlers.add(task)
                task.add_done_callback(handlers.discard)
            elif msg.type == WSMsgType.BINARY:
                state.stats.reject("malformed")
                log.warning("view_control_rejected", op="?", reason="malformed", error="a binary message")
                await _reply(ws, 0, False, "controls are JSON text messages")
    finally:
        state.pages -= 1
        state.sockets.discard(ws)
        state.source.follow(id(ws), None)
        pusher.cancel()
        for t in (pusher, *handlers):
            with contextlib.suppress(asyncio.CancelledError, ConnectionError):
                await t
    return ws


async def _index(_request: web.Request) -> web.FileResponse:
    return web.FileResponse(STATIC / "index.html")


async def _state(request: web.Request) -> web.Response:
    return web.json_response(request.app[STATE].snapshot())


def make_app(state: ViewState | None = None) -> web.Application:
    """The view's aiohttp application (its state under app[STATE])."""
    app = web.Application()
    app[STATE] = state or ViewState(Waiting("starting"))
    app.router.add_get("/", _index)
    app.router.add_get("/ws", _ws)
    app.router.add_get("/api/state", _state)
    app.router.add_static("/static/", STATIC)
    return app
