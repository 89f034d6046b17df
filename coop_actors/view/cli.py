"""``coop view``: serve the live view of a run, or the replay of a trace, and ``coop run --view``'s child."""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import math
import os
import select
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import structlog

from coop_actors.exits import Handler
from protocol.errors import CoopError, KeySchemeError, ScenarioError

if TYPE_CHECKING:
    from aiohttp.web import AppRunner

    from coop_actors.view.foxglove_bridge import FoxgloveBridge

__all__ = ["VIEW_COMMANDS", "ViewOptions", "add_view_parser", "serve", "view_alongside"]

log = structlog.get_logger("coop.view")

START_S = 20.0  # how long `coop run --view` waits for its view to print its address
RUN_INFO_WAIT_S = 1.0  # how long a view without --scenario asks the world for it (a secure run's policy may not answer)
NICE = 10  # the view is an observer: on a busy machine the scheduler should run the fleet first


@dataclass(frozen=True, slots=True)
class ViewOptions:
    """What `coop view` was asked to show, and where."""

    run: str | None = None  # a run id; None with no trace: whichever run starts next, one after another
    trace: str | None = None
    host: str = "127.0.0.1"
    port: int = 0
    connect: str | None = None
    scenario: str | None = None
    wait_s: float = 30.0
    fps: float = 5.0
    parent: int | None = None
    foxglove: int | None = None  # the port of a Foxglove WebSocket server for the live run (0: any free one)
    page: bool = True


def add_view_parser(sub: Any) -> None:
    """The ``view`` sub-command."""
    p = sub.add_parser(
        "view",
        help="watch and steer a live run in the browser, or replay a recorded trace",
        description="Serves a page at http://HOST:PORT/ (printed on stdout as 'view URL'). With RUN_ID it shows that "
        "live run; with TRACE.mcap a replay with a scrubber; with neither, the live run on this machine, or each run "
        "that starts after it, one after another.",
    )
    p.add_argument("source", nargs="?", default=None, metavar="RUN_ID|TRACE.mcap")
    p.add_argument("--port", type=int, default=0, help="port to serve on (default: any free one)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default: loopback only)")
    p.add_argument("--connect", default=None, help="router endpoint of a run not registered on this machine")
    p.add_argument(
        "--scenario", default=None, help="the run's scenario (name or TOML), for the creatures' kinds, arms and rings"
    )
    p.add_argument("--wait", type=float, default=30.0, metavar="S", help="how long to wait for RUN_ID to start")
    p.add_argument("--fps", type=float, default=5.0, help="most scenes a second sent to each page (default 5)")
    p.add_argument(
        "--foxglove",
        type=int,
        nargs="?",
        const=0,
        default=None,
        metavar="PORT",
        help="also serve the live run to Foxglove over its WebSocket protocol (printed as 'foxglove ws://HOST:PORT'; "
        "default: any free port); needs the foxglove extra",
    )
    p.add_argument("--no-page", action="store_true", help="serve no page, only --foxglove")
    p.add_argument("--parent", type=int, default=None, help=argparse.SUPPRESS)  # coop run --view: die with it


def _options(args: argparse.Namespace) -> ViewOptions:
    """Check the command line; a bad value is a ScenarioError (exit 2) naming the option."""
    from protocol.keys import check_run_id

    if not 0 <= args.port <= 65535:
        raise ScenarioError(f"--port {args.port}: must be 0..65535 (0: any free port)")
    if not (math.isfinite(args.fps) and 0.5 <= args.fps <= 60):
        raise ScenarioError(f"--fps {args.fps}: must be between 0.5 and 60")
    if not (math.isfinite(args.wait) and args.wait >= 0):
        raise ScenarioError(f"--wait {args.wait}: must be >= 0 seconds")
    src: str | None = args.source
    run = trace = None
    if src is not None and (src.endswith(".mcap") or os.sep in src or Path(src).is_file()):
        if not Path(src).is_file():
            raise ScenarioError(f"trace {src!r} does not exist")
        trace = src
    elif src is not None:
        try:
            run = check_run_id(src)
        except KeySchemeError as exc:
            raise ScenarioError(f"{src!r} is neither a trace file nor a run id: {exc}") from None
    if args.connect and run is None:
        raise ScenarioError("--connect needs a RUN_ID: the router's endpoint names no run")
    if args.foxglove is not None:
        from coop_actors.view.foxglove_bridge import require_foxglove

        if not 0 <= args.foxglove <= 65535:
            raise ScenarioError(f"--foxglove {args.foxglove}: must be 0..65535 (0: any free port)")
        if trace is not None:
            raise ScenarioError("--foxglove serves live runs: open a trace in Foxglove itself")
        require_foxglove()
    if args.no_page and args.foxglove is None:
        raise ScenarioError("--no-page needs --foxglove: there would be nothing to watch")
    if args.scenario:
        from coop_actors.view.live import scenario_members

        scenario_members(args.scenario)  # a bad name or file fails here, before anything is served
    return ViewOptions(
        run,
        trace,
        args.host,
        args.port,
        args.connect,
        args.scenario,
        args.wait,
        args.fps,
        args.parent,
        args.foxglove,
        not args.no_page,
    )


async def _attach(
    state: Any, info: dict[str, Any], opts: ViewOptions, stop: asyncio.Event, bridge: FoxgloveBridge | None
) -> None:
    """Show one live run until it ends (or stop): one more subscriber on its bus, nothing more."""
    import msgspec

    from coop_actors.scenarios import resolve_scenario
    from coop_actors.view.live import FLUSH_S, LiveFeed, asked_scenario
    from coop_actors.view.scene import layout_scene, members_of
    from coop_actors.view.sources import NEVER_WAKES, LiveSource
    from protocol.transport import Bus, client_config

    run_id, endpoint = str(info["run_id"]), opts.connect or str(info["endpoint"])
    # A secure run registers its keys folder: the view then listens, and commands, as its operator.
    config = str(Path(info["secure"]) / "operator.json5") if info.get("secure") else None
    with Bus(client_config([endpoint], config), run_id, asyncio.get_running_loop()) as bus:
        # The scenario gives the creatures' kinds, arms and rings, and the picture drawn before the first scene.
        scenario = (
            resolve_scenario(opts.scenario)
            if opts.scenario
            else await asyncio.to_thread(asked_scenario, bus, run_id, RUN_INFO_WAIT_S)
        )
        members = members_of(msgspec.to_builtins(scenario)) if scenario is not None else {}
        feed = LiveFeed(run_id, members, bus.rejects.reject)
        feed.layout = layout_scene(run_id, scenario, members) if scenario is not None else None
        keys = feed.keys
        src = LiveSource(feed, bus, endpoint, int(info.get("pid") or 0), state.stats, config)
        # What nobody waits on (world frames, decisions, verdicts) and the launcher's answers; observations only
        # of the creatures a page has selected (`LiveSource.follow`). No sample wakes the loop: the flusher
        # below takes them all, FLUSH_S apart.
        on_raw = feed.on_raw if bridge is None else bridge.attach(feed)
        src.handoffs = [bus.subscribe_raw(key, on_raw) for key in (keys.trace_all, keys.proc)]
        for h in src.handoffs:
            h.wake_at = NEVER_WAKES

        async def flush() -> None:
            while True:
                src.flush()
                await asyncio.sleep(FLUSH_S)

        state.swap(src)
        log.info("view_attached", run=run_id, endpoint=endpoint)
        flusher = asyncio.create_task(flush())
        try:
            await src.watch(stop)
        finally:
            flusher.cancel()
            src.flush()  # the last frame and the verdicts may still be waiting
            src.close()
        log.info(
            "view_run_ended",
            run=run_id,
            outcome=feed.ended,
            messages=feed.received,
            rejected=bus.rejects.total,
            handoff_overflow=bus.handoff_overflow,
        )


async def _follow(state: Any, opts: ViewOptions, stop: asyncio.Event, bridge: FoxgloveBridge | None = None) -> int:
    """Show opts.run (or each run that starts) live; returns an exit code."""
    from coop_actors.view.live import find_run
    from coop_actors.view.sources import Waiting

    seen: set[str] = set()
    while not stop.is_set():
        if not seen:  # later, an ended run stays on the page until the next one starts
            state.swap(Waiting(f"waiting for run {opts.run}" if opts.run else "waiting for a run to start"))
        if opts.run is not None and opts.connect:
            info: dict[str, Any] | None = {"run_id": opts.run, "endpoint": opts.connect, "pid": 0}
        else:
            info = await find_run(opts.run, seen, stop, opts.wait_s if opts.run else math.inf)
        if info is None:
            if stop.is_set():
                break
            log.error("view_no_run", run=opts.run, waited_s=opts.wait_s)
            sys.stderr.write(f"coop view: run {opts.run} did not start within {opts.wait_s:g} s\n")
            return 1
        seen.add(str(info["run_id"]))
        await _attach(state, info, opts, stop, bridge)
        if opts.run is not None:
            await stop.wait()  # an ended run stays on the page (its controls are refused) until the view stops
    return 0


async def serve(opts: ViewOptions) -> int:
    """Serve the page (and Foxglove, if asked) until SIGTERM or SIGINT; returns an exit code."""
    from coop_actors.view.server import ViewState
    from coop_actors.view.sources import ReplaySource, Waiting

    with contextlib.suppress(OSError):
        os.nice(NICE)
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(sig, stop.set)
    if opts.parent is not None:
        from coop_actors.forkserver import die_with_parent

        die_with_parent(signal.SIGTERM)
        if os.getppid() != opts.parent:
            return 0  # the parent is gone already: nobody is left to watch for
    state = ViewState(Waiting("starting"), fps=opts.fps)
    if opts.trace is not None:
        from coop_actors.trace.reader import TraceReader
        from coop_actors.view.replay import load_replay

        def load() -> Any:
            with TraceReader(opts.trace or "") as reader:
                return load_replay(reader)

        state.swap(ReplaySource(await asyncio.to_thread(load)))
    runner = await _serve_page(state, opts) if opts.page else None
    bridge: FoxgloveBridge | None = None
    try:
        if opts.foxglove is not None:
            from coop_actors.view.foxglove_bridge import FoxgloveBridge

            bridge = FoxgloveBridge.start(opts.host, opts.foxglove)
            sys.stdout.write(f"foxglove {bridge.url}\n")  # after the page's line, which `view_alongside` reads first
            sys.stdout.flush()
        if opts.trace is not None:
            await stop.wait()
            return 0
        return await _follow(state, opts, stop, bridge)
    finally:
        if bridge is not None:
            bridge.close()
        await state.close_pages()
        if runner is not None:
            await runner.cleanup()


async def _serve_page(state: Any, opts: ViewOptions) -> AppRunner:
    """Start serving the page on opts.host:opts.port and print its address; the runner, to clean up."""
    from aiohttp import web

    from coop_actors.view.server import make_app

    runner = web.AppRunner(make_app(state), access_log=None, handle_signals=False, shutdown_timeout=2.0)
    await runner.setup()
    try:
        site = web.TCPSite(runner, opts.host, opts.port)
        try:
            await site.start()
        except OSError as exc:
            raise CoopError(f"cannot serve on {opts.host}:{opts.port}: {exc.strerror or exc}") from None
    except BaseException:
        await runner.cleanup()
        raise
    host, port = runner.addresses[0][:2]
    url = f"http://{'[' + host + ']' if ':' in host else host}:{port}/"
    sys.stdout.write(f"view {url}\n")
    sys.stdout.flush()
    log.info("view_ready", url=url, mode=state.source.mode)
    return runner


def _cmd_view(args: argparse.Namespace) -> int:
    return asyncio.run(serve(_options(args)))


@contextmanager
def view_alongside(run_id: str, scenario: str) -> Iterator[str]:
    """`coop view RUN_ID` beside a run about to launch: yields its address; stopped by its pid at the end."""
    argv = [sys.executable, "-m", "coop_actors", "view", run_id, "--scenario", scenario, "--parent", str(os.getpid())]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, text=True)
    try:
        deadline, line = time.monotonic() + START_S, ""
        assert proc.stdout is not None
        while not line and proc.poll() is None and time.monotonic() < deadline:
            ready, _, _ = select.select([proc.stdout], [], [], max(0.0, deadline - time.monotonic()))
            line = proc.stdout.readline() if ready else ""
        if not line.startswith("view "):
            raise CoopError(f"the view did not start (pid {proc.pid}, exit code {proc.poll()})")
        url = line.split()[1]
        sys.stderr.write(f"view {url} (live while the run lasts)\n")
        sys.stderr.flush()
        yield url
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        if proc.stdout is not None:
            proc.stdout.close()


VIEW_COMMANDS: dict[str, Handler] = {"view": _cmd_view}
