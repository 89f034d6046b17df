"""The ``--robot`` notation: ``key=value[,key=value...]`` for every creature, ``NAME:key=value,...`` for one.

Keys are the fields of ``protocol.robot.RobotFaults`` (``sonar_miss=0.05,slip=0.1,grasp_fail=0.1``,
``r2:stall=0.01,stall_ticks=8``, ``battery=600,recharge=1``); several specs add up, a later one winning.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import msgspec

from protocol.errors import ScenarioError
from protocol.notation import key_values
from protocol.robot import ROBOT_KEYS, RobotFaults, RobotPlan

__all__ = ["ROBOT_GRAMMAR", "format_robot", "normal_robot", "parse_robot", "parse_robot_specs"]

ROBOT_GRAMMAR = """robot faults (--robot, repeatable; NAME: for one creature):
  sonar_miss, sonar_phantom, sonar_noise=UNITS     the ring: a reading dropped, a phantom, range noise (sd)
  vision_fail, vision_misread, vision_bias=F, vision_noise=UNITS   vision: a failed scan, another class,
                                                   a ranging bias (fraction) and Gaussian error (sd)
  slip, drift=DEGREES, stall, stall_ticks=K        wheels: a move cut to 10-90 %, heading error (sd), a stall
  grasp_fail, tow_slip                             the arm: a grasp fails, the tow slips off
  battery=UNITS, arm_cost=UNITS, recharge=0|1      power: charge in units of travel; flat stops it for good
  loop_stall, loop_stall_ticks=K                   timing: the loop stalls, its act reaches the world K ticks late
  e.g. --robot sonar_miss=0.05,slip=0.1,grasp_fail=0.1 --robot r2:stall=0.01"""


def _value(key: str, text: str, where: str) -> Any:
    if key == "recharge":
        if text not in ("0", "1", "true", "false"):
            raise ScenarioError(f"{where}: recharge={text!r} is not 0 or 1")
        return text in ("1", "true")
    try:
        number = float(text)
    except ValueError:
        raise ScenarioError(f"{where}: {key}={text!r} is not a number") from None
    return int(number) if key.endswith("_ticks") and number == int(number) else number


def parse_robot(spec: str) -> tuple[str | None, dict[str, Any]]:
    """One spec as (the creature it names or None for all, its fields); every value checked against its range."""
    where = f"--robot {spec!r}"
    head, colon, rest = spec.strip().partition(":")
    name, body = (head.strip(), rest) if colon else (None, head)
    if name is not None and not name:
        raise ScenarioError(f"{where}: expected [NAME:]key=value[,key=value], e.g. r2:stall=0.01")
    fields: dict[str, Any] = {}
    known = f"a robot fault ({', '.join(ROBOT_KEYS)})"
    for key, value in key_values(body, where, ROBOT_KEYS, "sonar_miss=0.05", known):
        fields[key] = _value(key, value, where)
    try:
        msgspec.convert(fields, RobotFaults)
    except msgspec.ValidationError as exc:
        raise ScenarioError(f"{where}: {exc}") from None
    return name, fields


_PERFECT = RobotFaults()


def parse_robot_specs(specs: Iterable[str], base: RobotPlan | None = None, names: Iterable[str] = ()) -> RobotPlan:
    """Several specs on top of a plan (a scenario's own); a creature not in `names` (when given) is refused."""
    plan = base if base is not None else RobotPlan()
    known = set(names)
    common = {k: getattr(plan, k) for k in ROBOT_KEYS}
    own = {n: msgspec.to_builtins(f) for n, f in plan.creatures.items()}
    for spec in specs:
        name, fields = parse_robot(spec)
        if name is None:
            common.update(fields)
        elif known and name not in known:
            raise ScenarioError(f"--robot {spec!r}: no creature named {name!r}")
        elif zeroed := sorted(k for k, v in fields.items() if v == getattr(_PERFECT, k)):
            # An override adds to the common setting; it cannot take a fault away (it would be silently kept).
            raise ScenarioError(
                f"--robot {spec!r}: {name}'s {', '.join(zeroed)} would be the default, and an override cannot"
                " take away a fault the common setting gives; give it to the other creatures by name instead"
            )
        else:
            own.setdefault(name, {}).update(fields)
    try:
        return msgspec.convert({**common, "creatures": own, "phases": msgspec.to_builtins(plan.phases)}, RobotPlan)
    except msgspec.ValidationError as exc:
        raise ScenarioError(f"--robot: {exc}") from None


def _fields(f: RobotFaults) -> str:
    doc = msgspec.to_builtins(f)  # omit_defaults: only what is set
    return ",".join(f"{k}={int(v) if isinstance(v, bool) else f'{v:g}'}" for k, v in doc.items())


def format_robot(plan: RobotPlan) -> list[str]:
    """The specs that give the plan's setting and overrides (parse_robot_specs' inverse; phases are live only)."""
    out = [] if plan.base.is_empty else [_fields(plan.base)]
    out += [f"{n}:{_fields(f)}" for n, f in sorted(plan.creatures.items()) if not f.is_empty]
    return out


def normal_robot(spec: str) -> str:
    """A spec in its canonical spelling (keys in field order, numbers as %g)."""
    name, fields = parse_robot(spec)
    text = _fields(msgspec.convert(fields, RobotFaults))
    return f"{name}:{text}" if name is not None else text
