"""Operator commands to a live run: ``coop cmd ...`` and ``coop world ...`` over Zenoh.

A running launcher registers its run (id and router endpoint) in a small file, so a
command can be addressed by run id alone.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from coop_actors.exits import EXIT_OK, EXIT_USAGE, one_line
from protocol.errors import BusError, CoopError, ScenarioError

__all__ = ["OPERATOR_COMMANDS", "add_operator_parsers", "live_runs", "register_run", "runs_dir", "unregister_run"]


def runs_dir() -> Path:
    """Where live runs register themselves (per user, on this machine)."""
    base = os.environ.get("XDG_RUNTIME_DIR") or tempfile.gettempdir()
    return Path(base) / f"coop-runs-{os.getuid()}"


def register_run(run_id: str, endpoint: str, pid: int, secure: str | None = None) -> Path:
    """Say that a run is live here: its router's endpoint, and a secure run's keys folder."""
    d = runs_dir()
    d.mkdir(parents=True, exist_ok=True)
    path = d / f"{run_id}.json"
    path.write_text(json.dumps({"run_id": run_id, "endpoint": endpoint, "pid": pid, "secure": secure}))
    return path


def unregister_run(run_id: str) -> None:
    (runs_dir() / f"{run_id}.json").unlink(missing_ok=True)


def live_runs() -> dict[str, dict[str, Any]]:
    """The runs registered on this machine whose launcher is still alive, by run id, oldest first."""
    out: dict[str, dict[str, Any]] = {}
    d = runs_dir()
    for p in sorted(d.glob("*.json"), key=lambda p: p.stat().st_mtime) if d.is_dir() else []:
        try:
            info = json.loads(p.read_text())
            os.kill(int(info["pid"]), 0)
        except (OSError, ValueError, KeyError):
            continue
        out[str(info["run_id"])] = info
    return out


def _endpoint(args: argparse.Namespace) -> tuple[str, str, str | None]:
    """The run, its router's endpoint and the operator's Zenoh config (a secure run's, else none)."""
    runs = live_runs()
    if args.run is None and args.connect is None:
        if not runs:
            raise ScenarioError("no live run on this machine (start one with coop run, or give --connect ENDPOINT)")
        if len(runs) > 1:
            raise ScenarioError(f"{len(runs)} live runs ({', '.join(sorted(runs))}): name one with --run RUN_ID")
        args.run = next(iter(runs))
    if args.run is None:
        raise ScenarioError("--connect: name the run too, with --run RUN_ID")
    info = runs.get(args.run, {})
    secure = args.secure or info.get("secure")
    config = None
    if secure:
        from coop_actors.keys import check_folder

        check_folder(Path(secure), ["operator"])
        config = str(Path(secure) / "operator.json5")
    if args.connect:
        from coop_actors.join import check_endpoint

        return args.run, check_endpoint(args.connect, "--connect"), config
    if not info:
        live = f"live: {', '.join(sorted(runs))}" if runs else "start one with coop run"
        raise ScenarioError(f"--run {args.run!r}: no such live run on this machine ({live})")
    return args.run, str(info["endpoint"]), config


def _build(args: argparse.Namespace, run: str) -> Any:
    from protocol.messages import AddObstacle, MoveObject, MoveTo, RemoveObject, Retrieve, Sleep, Wakeup

    env: dict[str, Any] = {"run": run, "sender": "operator", "inc": 0, "seq": os.getpid() % 65536, "tick": 0}
    verb = args.verb
    if verb == "retrieve":
        return Retrieve(**env, creature=args.creature, object=args.object)
    if verb == "move":
        return MoveTo(**env, creature=args.creature, x=args.x, y=args.y)
    if verb == "sleep":
        return Sleep(**env, creature=args.creature)
    if verb == "wakeup":
        return Wakeup(**env, creature=args.creature)
    if verb == "move-object":
        return MoveObject(**env, name=args.name, x=args.x, y=args.y)
    if verb == "add-obstacle":
        return AddObstacle(**env, name=args.name, shape=args.shape, size=args.size, x=args.x, y=args.y)
    if verb == "remove":
        return RemoveObject(**env, name=args.name)
    return _build_fault(args, env)


def _build_fault(args: argparse.Namespace, env: dict[str, Any]) -> Any:
    from protocol.messages import Heal, KillCreature, RestartCreature, SetFaults, SetRobotFaults, StartPartition
    from protocol.notation import parse_groups, parse_link_faults
    from protocol.robot_notation import parse_robot_specs

    verb = args.verb
    if verb == "kill":
        return KillCreature(**env, creature=args.creature)
    if verb == "restart":
        return RestartCreature(**env, creature=args.creature)
    if verb == "faults" and args.robot is not None:
        if (args.loss, args.latency, args.dup, args.reorder) != ("0", "1", "0", "0"):
            raise ScenarioError("--robot changes the robot faults alone: give the link faults in their own command")
        specs = [] if args.robot == ["none"] else args.robot
        parse_robot_specs(specs)  # a bad spec is refused here, before anything is sent
        return SetRobotFaults(**env, specs=specs)
    if verb == "faults":
        return SetFaults(**env, **parse_link_faults(args.loss, args.latency, args.dup, args.reorder, "--"))
    if verb == "partition":
        groups, oneway = parse_groups(args.groups)
        if args.ticks < 1:
            raise ScenarioError(f"--ticks {args.ticks}: a partition lasts at least 1 tick")
        return StartPartition(**env, groups=groups, ticks=args.ticks, oneway=oneway)
    if verb == "heal":
        return Heal(**env)
    if verb in ("pause", "continue"):
        from protocol.messages import Continue, Pause

        return Pause(**env) if verb == "pause" else Continue(**env)
    raise CoopError(f"unknown verb {verb!r}")


def send_command(run: str, endpoint: str, cmd: Any, timeout_s: float = 5.0, config_file: str | None = None) -> Any:
    """Send one command to the world of a live run and return its CmdReply (config_file: a secure run's)."""
    import msgspec
    import zenoh

    from protocol.codec import encode
    from protocol.keys import Keys
    from protocol.messages import CmdReply
    from protocol.transport import client_config

    try:
        session = zenoh.open(client_config([endpoint], config_file))
    except zenoh.ZError as exc:
        raise BusError(f"cannot reach run {run!r} at {endpoint}: {one_line(exc)}") from None
    deadline = time.monotonic() + timeout_s
    with session:
        # The world's queryable may not be declared yet (a run registers as soon as its router is up).
        while time.monotonic() < deadline:
            for reply in session.get(Keys(run).cmd, payload=encode(cmd), timeout=min(1.0, timeout_s)):
                if reply.ok is not None:
                    return msgspec.msgpack.decode(reply.ok.payload.to_bytes(), type=CmdReply)
            time.sleep(0.05)  # a retry interval, not synchronisation: nothing answered yet
    raise BusError(f"the world of run {run!r} did not answer within {timeout_s} s")


def _cmd(args: argparse.Namespace) -> int:
    from protocol.errors import KeySchemeError
    from protocol.keys import check_name

    for attr in ("creature", "object", "name"):
        if getattr(args, attr, None) is not None:
            try:
                check_name(getattr(args, attr))
            except KeySchemeError as exc:  # a name typed on the command line: bad input, exit 2
                raise ScenarioError(str(exc)) from None
    run, endpoint, config = _endpoint(args)
    reply = send_command(run, endpoint, _build(args, run), config_file=config)
    if reply.ok and args.verb in ("pause", "continue"):
        at = f"held after tick {reply.tick - 1}" if args.verb == "pause" else f"goes on from tick {reply.tick}"
        sys.stdout.write(f"ok: {args.verb}: the co-op {at}\n")
        return EXIT_OK
    if reply.ok:
        sys.stdout.write(f"ok: {args.verb} applies at tick {reply.tick}\n")
        return EXIT_OK
    # The world refused what was asked (a name it does not know, a value out of range): the input's fault.
    sys.stderr.write(f"coop {args.command} {args.verb}: the world refused it: {one_line(reply.error)}\n")
    return EXIT_USAGE


def _add_target(p: argparse.ArgumentParser, default: Any) -> None:
    """--run, --connect and --secure: which run a command goes to."""
    p.add_argument("--run", default=default, help="run id (default: the only live run)")
    p.add_argument("--connect", default=default, help="router endpoint, if the run is not registered here")
    p.add_argument(
        "--secure",
        default=default,
        metavar="DIR",
        help="the run's `coop keys` folder: the command goes on the operator's certificate "
        "(default: the folder a secure run registered here)",
    )


def add_operator_parsers(sub: Any) -> None:
    """The ``cmd`` and ``world`` sub-commands."""
    for group, verbs in (
        ("cmd", ("retrieve", "move", "sleep", "wakeup", "kill", "restart")),
        ("world", ("move-object", "add-obstacle", "remove", "faults", "partition", "heal", "pause", "continue")),
    ):
        p = sub.add_parser(group, help=f"send a {'creature' if group == 'cmd' else 'world'} command to a live run")
        _add_target(p, None)
        vs = p.add_subparsers(dest="verb", required=True)
        for verb in verbs:
            v = vs.add_parser(verb)
            # The same options after the verb too; suppressed defaults keep one given before it.
            _add_target(v, argparse.SUPPRESS)
            if verb in ("retrieve", "move", "sleep", "wakeup", "kill", "restart"):
                v.add_argument("creature")
            if verb == "retrieve":
                v.add_argument("object")
            if verb in ("move-object", "add-obstacle", "remove"):
                v.add_argument("name")
            if verb == "add-obstacle":
                v.add_argument("--shape", choices=("cylinder", "block", "triangle"), default="block")
                v.add_argument("--size", type=int, default=12)
            if verb in ("move", "move-object", "add-obstacle"):
                v.add_argument("x", type=int)
                v.add_argument("y", type=int)
            if verb == "faults":
                # Every link's faults from the next tick on, in place of the run's (kind overrides still add).
                v.add_argument("--loss", default="0", help="probability 0..1 (default 0)")
                v.add_argument("--latency", default="1", help="ticks, N or A..B (default 1)")
                v.add_argument("--dup", default="0", help="probability 0..1 (default 0)")
                v.add_argument("--reorder", default="0", help="probability 0..1 (default 0)")
                v.add_argument(
                    "--robot",
                    action="append",
                    metavar="SPEC",
                    help="the robot faults instead, in place of the run's ([NAME:]key=value,...; repeatable; none)",
                )
            if verb == "partition":
                v.add_argument("groups", help="G1/G2[/G3...][:oneway], e.g. b1,b2/r1,r2,r3")
                v.add_argument("--ticks", type=int, default=100, help="how long it lasts (default 100)")


OPERATOR_COMMANDS = {"cmd": _cmd, "world": _cmd}
