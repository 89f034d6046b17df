"""``coop run``: its options, how they resolve to a RunConfig, and the summary it prints."""

from __future__ import annotations

import argparse
import asyncio
import os
import sys
from pathlib import Path
from typing import Any

import msgspec

from coop_actors.exits import Handler
from coop_actors.run_text import judged, print_summary, summary_exit
from protocol.errors import ScenarioError
from protocol.faults import MAX_LATENCY
from protocol.notation import (
    check_names,
    format_kind,
    format_radio,
    parse_kill,
    parse_kinds,
    parse_partition,
    parse_probability,
    parse_radio,
    parse_range,
)

__all__ = ["RUN_COMMANDS", "add_run_parser"]


def add_run_parser(sub: Any) -> None:
    """The ``run`` sub-command."""
    run = sub.add_parser("run", help="run a scenario as a fleet of processes")
    run.add_argument("scenario", nargs="?", default="paper", help="built-in name or path to a TOML file")
    run.add_argument("--seed", type=int, default=1)
    run.add_argument("--max-ticks", type=int, default=None)
    run.add_argument(
        "--navigation",
        choices=("reactive", "map"),
        default=None,
        help="reactive: the paper's co-op; map: space maps shared by broadcast guide the way (default: the scenario's)",
    )
    run.add_argument("--loss", default=None, help="RF loss probability on every link")
    run.add_argument("--latency", default=None, help="RF latency in ticks: N or A..B")
    run.add_argument("--dup", default=None, help="RF duplication probability")
    run.add_argument(
        "--reorder", default=None, help="RF reorder probability: a message is held back and later ones overtake it"
    )
    run.add_argument(
        "--kind",
        action="append",
        default=None,
        metavar="SPEC",
        help="KIND:key=value[,key=value]: faults one RF message kind has on top of every link's, keys loss, dup, "
        "reorder and latency=A..B, e.g. help_req:loss=0.5 (repeatable, one per kind; replaces the scenario's own "
        "faults for that kind)",
    )
    run.add_argument(
        "--radio",
        default=None,
        metavar="SPEC",
        help="RANGE[:CERTAIN][:linear|log][:walls=W]: the RF medium's range; certain delivery within CERTAIN, none "
        "beyond RANGE, loss rising with distance between, W more loss per object across the line of sight",
    )
    run.add_argument(
        "--robot",
        action="append",
        default=None,
        metavar="SPEC",
        help="[NAME:]key=value[,...]: robot faults decided by the world, e.g. sonar_miss=0.05,slip=0.1,grasp_fail=0.1"
        " or r2:stall=0.01 (repeatable; keys: see `coop faults --help`)",
    )
    run.add_argument(
        "--partition", action="append", default=None, metavar="SPEC", help="START..END:G1/G2[:oneway] (repeatable)"
    )
    run.add_argument(
        "--kill", action="append", default=None, metavar="SPEC", help="CREATURE@TICK[+RESTART] (repeatable)"
    )
    run.add_argument(
        "--realtime", type=float, default=0.0, metavar="HZ", help="tick on a wall clock instead of lockstep"
    )
    run.add_argument(
        "--operator-every",
        type=int,
        default=None,
        metavar="TICKS",
        help="the operator's link reaches the creatures only every TICKS ticks (0: always; the paper's 40 minutes)",
    )
    run.add_argument(
        "--operator-delay", type=int, default=None, metavar="TICKS", help="the operator's commands arrive TICKS late"
    )
    run.add_argument("--zenoh-config", default=None, help="Zenoh config file for the sessions (see deploy/zenoh)")
    run.add_argument("--trace", default=None, metavar="PATH", help="record an MCAP trace here")
    run.add_argument("--no-trace", action="store_true", help="do not record a trace")
    run.add_argument("--json", action="store_true", help="print one JSON document on stdout")
    run.add_argument("--workdir", default=None, help="keep process logs and the summary in this folder")
    run.add_argument(
        "--bus",
        choices=("router", "peer", "world"),
        default=None,
        help="clients of the world service's own session as the run's router (the default: one process and one"
        " hop fewer), clients of a router process of their own (the default with --secure), or peers that send"
        " to each other directly",
    )
    run.add_argument(
        "--listen",
        default="127.0.0.1",
        metavar="HOST",
        help="address the run's router listens on (another host's creatures connect to it)",
    )
    run.add_argument(
        "--remote",
        action="append",
        default=None,
        metavar="CREATURE",
        help="a creature started on another host: the launcher prints its command and waits for it (repeatable)",
    )
    run.add_argument(
        "--secure",
        default=None,
        metavar="DIR",
        help="a `coop keys` folder: the router listens on mutual TLS only, each process uses its role's certificate",
    )
    run.add_argument(
        "--spawn",
        choices=("fork", "exec"),
        default="fork",
        help="start children from a pre-imported fork server (default) or with one exec each",
    )
    run.add_argument(
        "--view", action="store_true", help="serve the live view of the run in the browser (its address on stderr)"
    )


def _resolve_run(args: argparse.Namespace) -> Any:
    import msgspec

    from coop_actors.launcher import RunConfig, new_run_id
    from coop_actors.scenarios import resolve_scenario
    from protocol.faults import FaultPlan
    from protocol.scenario import parse_scenario

    sc = resolve_scenario(args.scenario)
    argv = [args.scenario, "--seed", str(args.seed)]
    faults: FaultPlan = sc.faults
    changes: dict[str, Any] = {}
    if args.loss is not None:
        changes["loss"] = parse_probability(args.loss, "--loss")
        argv += ["--loss", args.loss]
    if args.latency is not None:
        changes["latency"] = parse_range(args.latency, "--latency", maximum=MAX_LATENCY)
        argv += ["--latency", args.latency]
    if args.dup is not None:
        changes["dup"] = parse_probability(args.dup, "--dup")
        argv += ["--dup", args.dup]
    if args.reorder is not None:
        changes["reorder"] = parse_probability(args.reorder, "--reorder")
        argv += ["--reorder", args.reorder]
    if args.radio is not None:
        changes["radio"] = parse_radio(args.radio)
        argv += ["--radio", format_radio(changes["radio"])]
    if args.kind:
        kinds = parse_kinds(args.kind)
        changes["kinds"] = {**faults.kinds, **kinds}
        for kind, link in kinds.items():
            argv += ["--kind", format_kind(kind, link)]
    if args.robot:
        from protocol.robot_notation import format_robot, parse_robot_specs

        changes["robot"] = parse_robot_specs(args.robot, faults.robot, (c.name for c in sc.creatures))
        for spec in format_robot(changes["robot"]):
            argv += ["--robot", spec]
    if args.partition or args.kill:
        partitions = [parse_partition(s) for s in args.partition or []]
        kills = [parse_kill(s) for s in args.kill or []]
        check_names(partitions, kills, (c.name for c in sc.creatures))
        changes["partitions"] = [*faults.partitions, *partitions]
        changes["kills"] = [*faults.kills, *kills]
        for opt, specs in (("--partition", args.partition), ("--kill", args.kill)):
            for spec in specs or []:
                argv += [opt, spec]
    if changes:
        faults = msgspec.structs.replace(faults, **changes)
    data = msgspec.to_builtins(sc)
    data["faults"] = msgspec.to_builtins(faults)
    for opt, key in (("--operator-every", "every"), ("--operator-delay", "delay")):
        value = getattr(args, opt[2:].replace("-", "_"))
        if value is not None:
            if value < 0:
                raise ScenarioError(f"{opt}: {value} must be >= 0 ticks")
            data.setdefault("operator", {})[key] = value
            argv += [opt, str(value)]
    if args.navigation is not None:
        data["navigation"] = args.navigation
        argv += ["--navigation", args.navigation]
    if args.max_ticks is not None:
        if args.max_ticks < 1:
            raise ScenarioError(f"--max-ticks: {args.max_ticks} must be >= 1")
        data["max_ticks"] = args.max_ticks
        argv += ["--max-ticks", str(args.max_ticks)]
    if args.realtime < 0:
        raise ScenarioError(f"--realtime: {args.realtime} must be > 0 Hz")
    if args.realtime:
        argv += ["--realtime", str(args.realtime)]
    sc = parse_scenario(data)
    if args.bus is None:
        # A secure run's router enforces its access policy; every other run saves that process and a hop.
        args.bus = "router" if args.secure else "world"
    remote = _check_hosts(args, sc)
    if args.listen != "127.0.0.1":
        argv += ["--listen", args.listen]
    for name in remote:
        argv += ["--remote", name]
    # Every run is recorded unless told not to, as rosbag2 users expect of a robot run.
    run_id = new_run_id(sc.name, args.seed)
    trace = None if args.no_trace else (args.trace or os.path.join("traces", f"{run_id}.mcap"))
    if trace:
        os.makedirs(os.path.dirname(os.path.abspath(trace)), exist_ok=True)
    return RunConfig(
        scenario=sc,
        seed=args.seed,
        run_id=run_id,
        argv=argv,
        realtime_hz=args.realtime,
        config_file=args.zenoh_config,
        trace=trace,
        workdir=args.workdir,
        keep_workdir=args.workdir is not None,
        spawn=args.spawn,
        bus=args.bus,
        listen_host=args.listen,
        remote=remote,
        secure=_check_secure(args, sc),
    )


def _check_secure(args: argparse.Namespace, sc: Any) -> str | None:
    """The --secure folder, once it holds the authority and every role's key, certificate and config."""
    if args.secure is None:
        return None
    from coop_actors.keys import check_folder, roles_of

    if args.bus != "router":
        raise ScenarioError(f"--secure: a secure run's router enforces its policy; use --bus router, not {args.bus}")
    if args.zenoh_config:
        raise ScenarioError("--secure: each role's Zenoh config comes from the keys folder; drop --zenoh-config")
    folder: str = os.path.abspath(str(args.secure))
    check_folder(Path(folder), roles_of([c.name for c in sc.creatures]))
    return folder


def _check_hosts(args: argparse.Namespace, sc: Any) -> tuple[str, ...]:
    """Validate --listen and --remote against the scenario; the remote creatures' names."""
    import ipaddress

    try:
        ipaddress.ip_address(args.listen)
    except ValueError:
        raise ScenarioError(f"--listen {args.listen!r}: not an IP address") from None
    remote = tuple(dict.fromkeys(args.remote or []))
    names = {c.name for c in sc.creatures}
    for name in remote:
        if name not in names:
            raise ScenarioError(f"--remote {name!r}: no creature named {name!r}")
        for k in sc.faults.kills:
            if k.creature == name:
                raise ScenarioError(
                    f"--remote {name!r}: the scenario kills {name} at tick {k.tick}, and the launcher"
                    " cannot kill a process on another host"
                )
    if args.bus == "peer" and (remote or args.listen != "127.0.0.1"):
        raise ScenarioError("--bus peer: peers listen on 127.0.0.1 only; --listen and --remote need --bus router")
    return remote


def _cmd_run(args: argparse.Namespace) -> int:
    from coop_actors.launcher import launch

    cfg = _resolve_run(args)
    if args.view:
        from coop_actors.view.cli import view_alongside

        with view_alongside(cfg.run_id, args.scenario):
            summary = asyncio.run(launch(cfg))
    else:
        summary = asyncio.run(launch(cfg))
    summary = judged(summary)
    if args.json:
        sys.stdout.write(msgspec.json.encode(summary).decode() + "\n")
    else:
        print_summary(summary)
    return summary_exit(summary)


RUN_COMMANDS: dict[str, Handler] = {"run": _cmd_run}
