"""The processes the launcher starts: ``coop creature``, ``world-service``, ``router`` and ``record``.

Kept import-light: a fleet starts dozens of these, and each loads only what its own role needs.
"""

from __future__ import annotations

import argparse
import asyncio
import os
from collections.abc import Coroutine
from typing import Any, TypeVar

from coop_actors.exits import EXIT_FAILED, EXIT_OK, Handler

T = TypeVar("T")

__all__ = ["LOOP_ENV", "ROLE_COMMANDS", "add_record_parser", "add_role_parsers", "preload", "run_role"]


def preload() -> None:
    """What a fork server imports once for all its children: what every creature, router and recorder needs."""
    # The world adds numpy and shapely after the fork, so creatures do not carry their pages in their RSS.
    import uvloop  # noqa: F401

    import coop_actors.process  # noqa: F401


def _process_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--run-id", required=True)
    p.add_argument("--scenario", required=True, help="resolved scenario JSON written by the launcher")
    p.add_argument("--seed", type=int, required=True)
    p.add_argument("--connect", action="append", required=True)
    p.add_argument("--zenoh-config", default=None)
    p.add_argument("--peer", action="store_true", help="a peer session (the peer bus profile), not a client")


def add_role_parsers(sub: Any) -> None:
    """The sub-commands of the processes the launcher starts (no help: ``coop --help`` lists the user's verbs only)."""
    creature = sub.add_parser("creature", description="One creature process (started by the launcher).")
    _process_args(creature)
    creature.add_argument("--name", required=True)
    creature.add_argument("--inc", type=int, default=1)
    creature.add_argument("--realtime", action="store_true")

    world = sub.add_parser("world-service", description="The world service process (started by the launcher).")
    _process_args(world)
    world.add_argument("--summary", required=True)
    world.add_argument("--launch-time", type=float, default=0.0)
    world.add_argument("--realtime", type=float, default=0.0)
    world.add_argument("--recorded", action="store_true", help="a recorder is part of the run: publish every frame")
    world.add_argument(
        "--listen", action="append", default=[], help="be the run's router, listening here (the world bus profile)"
    )

    router = sub.add_parser("router", description="A Zenoh router for one run (started by the launcher).")
    router.add_argument("--listen", action="append", required=True)
    router.add_argument("--run-id", default=None, help="the run this router serves (for ps and logs)")
    router.add_argument("--zenoh-config", default=None)
    router.add_argument("--gossip", action="store_true", help="tell peers about each other (the peer bus profile)")
    router.add_argument(
        "--acl",
        default=None,
        metavar="NAMES",
        help="enforce the run's access policy for these creatures (needs --run-id)",
    )


def add_record_parser(sub: Any) -> None:
    """``coop record``: a run's bus traffic to MCAP (started by the launcher; also ``python -m coop_actors.trace``)."""
    rec = sub.add_parser("record", description="Record a run's bus traffic to MCAP (started by the launcher).")
    _process_args(rec)
    rec.add_argument("--out", required=True, help="the MCAP file to write")
    rec.add_argument("--no-scene", action="store_true", help="do not write the foxglove.SceneUpdate channel")
    rec.add_argument("--realtime", type=float, default=0.0, help="the run's wall-clock rate (0: lockstep)")


SAMPLE_ENV = "COOP_SAMPLE"
LOOP_ENV = "COOP_LOOP"
"""``uvloop`` (the default) or ``asyncio``: the event loop of the creature, world and recorder processes."""


def _runner() -> asyncio.Runner:
    # uvloop carries the zero-work lockstep 12-29 % faster than asyncio's own loop (bench_fleet.py --options);
    # the loop never changes what a run does, only how soon (the lockstep does not read the loop's time).
    if os.environ.get(LOOP_ENV, "uvloop") == "uvloop":
        import uvloop

        return asyncio.Runner(loop_factory=uvloop.new_event_loop)
    return asyncio.Runner()


def run_role(main: Coroutine[Any, Any, T], suffix: str) -> T:
    """Run a process's main coroutine.

    With COOP_PROFILE=PATH, under cProfile, its stats in PATH + suffix; with COOP_SAMPLE=DIR, under the
    pyinstrument sampler, its profile in DIR/<role><suffix>.txt and .json (``coop_actors.sampling``).
    """
    path = os.environ.get("COOP_PROFILE")
    sample = os.environ.get(SAMPLE_ENV)
    with _runner() as runner:
        if sample:
            from coop_actors.sampling import sampled

            return sampled(lambda: runner.run(main), sample, suffix)
        if not path:
            return runner.run(main)
        import cProfile

        prof = cProfile.Profile()
        try:
            return prof.runcall(runner.run, main)
        finally:
            prof.dump_stats(path + suffix)


def _load_resolved(path: str) -> Any:
    import msgspec

    from protocol.scenario import Scenario

    with open(path, "rb") as f:
        return msgspec.json.decode(f.read(), type=Scenario)


def _cmd_creature(args: argparse.Namespace) -> int:
    import structlog

    from coop_actors.process import CreatureOptions, run_creature

    sc = _load_resolved(args.scenario)
    opts = CreatureOptions(
        args.run_id,
        args.name,
        args.inc,
        args.seed,
        args.connect,
        args.zenoh_config,
        realtime=args.realtime,
        peer=args.peer,
    )
    structlog.contextvars.bind_contextvars(run=args.run_id, creature=args.name)

    run_role(run_creature(opts, sc), "." + args.name)
    return EXIT_OK


def _cmd_world(args: argparse.Namespace) -> int:
    from world_service.service import WorldOptions, run_world

    sc = _load_resolved(args.scenario)
    opts = WorldOptions(
        args.run_id,
        args.seed,
        args.connect,
        args.summary,
        args.zenoh_config,
        args.launch_time,
        args.realtime,
        peer=args.peer,
        listen=tuple(args.listen),
        recorded=args.recorded,
    )

    outcome = run_role(run_world(opts, sc), "")
    return EXIT_OK if outcome != "startup_failed" else EXIT_FAILED


def _cmd_router(args: argparse.Namespace) -> int:
    from coop_actors.router import serve_router
    from protocol.acl import access_control
    from protocol.errors import ScenarioError

    access = None
    if args.acl is not None:
        if args.run_id is None:
            raise ScenarioError("router --acl: the policy names the run's keys; give --run-id")
        access = access_control(args.run_id, [n for n in args.acl.split(",") if n])
    return serve_router(args.listen, args.zenoh_config, args.gossip, access)


def _cmd_record(args: argparse.Namespace) -> int:
    from coop_actors.trace.recorder import RecorderOptions, run_recorder

    opts = RecorderOptions(
        args.run_id,
        args.seed,
        args.scenario,
        args.out,
        args.connect,
        args.zenoh_config,
        scenes=not args.no_scene,
        peer=args.peer,
        realtime_hz=args.realtime,
    )
    return run_role(run_recorder(opts), ".recorder")


ROLE_COMMANDS: dict[str, Handler] = {
    "creature": _cmd_creature,
    "world-service": _cmd_world,
    "router": _cmd_router,
    "record": _cmd_record,
}
