"""Operator commands as the world turns them into changes (pure): scheduled ones, and faults changed live."""

from __future__ import annotations

from collections.abc import Collection
from typing import Any

import msgspec

from protocol.errors import ScenarioError
from protocol.faults import FaultPlan, LinkPhase, Partition, healed, with_link_phase, with_partition
from protocol.messages import (
    AddObstacle,
    Command,
    Heal,
    KillCreature,
    MoveObject,
    MoveTo,
    RemoveObject,
    RestartCreature,
    Retrieve,
    SetFaults,
    SetRobotFaults,
    Sleep,
    StartPartition,
    Wakeup,
)
from protocol.robot import RobotPhase
from protocol.robot_notation import parse_robot_specs
from protocol.scenario import ScheduledCommand
from world_service.interventions import InterventionError

__all__ = ["FAULT_COMMANDS", "PLAN_COMMANDS", "check_fault_command", "live_plan", "scheduled_to_command"]

PLAN_COMMANDS = (SetFaults, SetRobotFaults, StartPartition, Heal)
FAULT_COMMANDS = (*PLAN_COMMANDS, KillCreature, RestartCreature)  # protocol.messages.FaultCommand, as a tuple


def scheduled_to_command(run: str, sc: ScheduledCommand, seq: int) -> Command:
    """Turn a scenario's scheduled command into the wire command the operator CLI would send."""
    env: dict[str, Any] = {"run": run, "sender": "operator", "inc": 0, "seq": seq, "tick": sc.tick}
    x, y = round(sc.x), round(sc.y)
    match sc.cmd:
        case "retrieve":
            return Retrieve(**env, creature=sc.creature or "", object=sc.object or "")
        case "move":
            return MoveTo(**env, creature=sc.creature or "", x=x, y=y)
        case "sleep":
            return Sleep(**env, creature=sc.creature or "")
        case "wakeup":
            return Wakeup(**env, creature=sc.creature or "")
        case "move-object":
            return MoveObject(**env, name=sc.object or "", x=x, y=y)
        case "add-obstacle":
            return AddObstacle(**env, name=sc.object or "", shape=sc.shape, size=round(sc.size), x=x, y=y)
        case "remove":
            return RemoveObject(**env, name=sc.object or "")
    raise AssertionError(sc.cmd)


def check_fault_command(creatures: Collection[str], alive: Collection[str], cmd: Command) -> None:
    """Raise InterventionError when a live fault command names an unknown creature or cannot be done."""
    if isinstance(cmd, KillCreature | RestartCreature):
        if cmd.creature not in creatures:
            raise InterventionError(f"no creature named {cmd.creature!r}")
        if isinstance(cmd, KillCreature) and cmd.creature not in alive:
            raise InterventionError(f"{cmd.creature} is not alive")
    elif isinstance(cmd, SetFaults):
        if cmd.latency_hi < cmd.latency_lo:
            raise InterventionError(f"latency {cmd.latency_lo}..{cmd.latency_hi}: the end comes before the start")
    elif isinstance(cmd, SetRobotFaults):
        try:
            parse_robot_specs(cmd.specs, names=creatures)
        except ScenarioError as exc:
            raise InterventionError(str(exc)) from None
    elif isinstance(cmd, StartPartition):
        names = [n for g in cmd.groups for n in g]
        unknown = sorted(set(names) - set(creatures))
        if unknown:
            raise InterventionError(f"partition: no creature named {', '.join(map(repr, unknown))}")
        if len(cmd.groups) < 2 or any(not g for g in cmd.groups):
            raise InterventionError("partition: needs at least two non-empty groups")
        if len(set(names)) != len(names):
            raise InterventionError("partition: a creature is in two groups")


def live_plan(
    plan: FaultPlan, cmd: SetFaults | SetRobotFaults | StartPartition | Heal, tick: int
) -> tuple[FaultPlan, str]:
    """The plan after a live change that takes effect at tick, and a line saying what changed."""
    if isinstance(cmd, SetRobotFaults):
        # In place of the run's robot faults, as SetFaults is of its link faults: none at all clears them.
        given = parse_robot_specs(cmd.specs)
        robot = RobotPhase(start=tick, faults=given.base, creatures=given.creatures)
        text = "robot " + (";".join(cmd.specs) or "none")
        return msgspec.structs.replace(plan, robot=plan.robot.with_phase(robot)), text
    if isinstance(cmd, SetFaults):
        lat = (cmd.latency_lo, cmd.latency_hi)
        phase = LinkPhase(start=tick, loss=cmd.loss, latency=lat, dup=cmd.dup, reorder=cmd.reorder)
        text = f"loss={cmd.loss:g} latency={lat[0]}..{lat[1]} dup={cmd.dup:g} reorder={cmd.reorder:g}"
        return with_link_phase(plan, phase), text
    if isinstance(cmd, StartPartition):
        end = tick + cmd.ticks
        part = Partition(start=tick, end=end, groups=[list(g) for g in cmd.groups], oneway=cmd.oneway)
        groups = "/".join(",".join(g) for g in cmd.groups)
        return with_partition(plan, part), f"partition {tick}..{end}:{groups}{':oneway' if cmd.oneway else ''}"
    return healed(plan, tick), "heal"
