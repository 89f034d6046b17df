"""Robot faults: what the world may do wrong to a creature's sensors, motors, arm, battery and timing (pure).

Every decision is a hash of (seed, creature, incarnation, tick, kind, index), like the RF decisions, so
one seed gives one schedule of robot faults in a fleet and in the in-process engine, and a checker can
recompute each one. Rates are probabilities per opportunity (a tick with a ring reading, a vision answer,
a moving tick, a grasp, a towing tick); magnitudes are in work-area units, degrees or ticks.
"""

from __future__ import annotations

import hashlib
import struct
from statistics import NormalDist
from typing import Annotated

import msgspec
from msgspec import Meta, Struct, field

__all__ = [
    "FAIR",
    "RATE_KINDS",
    "ROBOT_KEYS",
    "RobotFaults",
    "RobotPhase",
    "RobotPlan",
    "fair_robot",
    "robot_draw",
    "robot_gauss",
]

Rate = Annotated[float, Meta(ge=0.0, le=1.0)]
Units = Annotated[float, Meta(ge=0.0, le=1000.0)]
Ticks = Annotated[int, Meta(ge=1, le=1000)]


class RobotFaults(Struct, frozen=True, forbid_unknown_fields=True, omit_defaults=True):
    """Faults of one creature's hardware; every default is a perfect robot."""

    # sonar ring, each tick it has a reading (miss, noise) or none (phantom)
    sonar_miss: Rate = 0.0  # the reading is dropped: a false negative
    sonar_phantom: Rate = 0.0  # a return at a random angle and range inside the ring: a false positive
    sonar_noise: Units = 0.0  # standard deviation of the range noise, in units
    # vision, each answer to :locate or :identify-object-at
    vision_fail: Rate = 0.0  # the scan fails outright
    vision_misread: Rate = 0.0  # the object is taken for another class among those known
    vision_bias: Annotated[float, Meta(ge=-0.5, le=0.5)] = 0.0  # ranging bias, a fraction of the distance
    vision_noise: Units = 0.0  # standard deviation of the ranging error, in units
    # wheels, each tick the creature asks to move
    slip: Rate = 0.0  # the move covers only a fraction (uniform in 0.1..0.9) of what was asked
    drift: Annotated[float, Meta(ge=0.0, le=90.0)] = 0.0  # standard deviation of the heading error, degrees
    stall: Rate = 0.0  # the motors stall for stall_ticks ticks (each tick's draw starts or extends a stall)
    stall_ticks: Ticks = 5
    # arm
    grasp_fail: Rate = 0.0  # a grasp in reach fails
    tow_slip: Rate = 0.0  # each towing tick: the tow slips off and stays where it is
    # power: 0 is a battery that never drains; else its charge in units of travel
    battery: Annotated[float, Meta(ge=0.0, le=1e7)] = 0.0
    arm_cost: Units = 20.0  # charge one grasp costs (and one tick of towing costs 1 more per unit moved)
    recharge: bool = False  # a creature back within its radius of where it started recharges (a fuel-bot)
    # timing: the control loop stalls, so the act of that tick reaches the world loop_stall_ticks ticks late
    loop_stall: Rate = 0.0  # drawn each tick the loop is not stalled already
    loop_stall_ticks: Ticks = 2

    @property
    def is_empty(self) -> bool:
        return self == _PERFECT


_PERFECT = RobotFaults()

ROBOT_KEYS: tuple[str, ...] = tuple(RobotFaults.__struct_fields__)
RATE_KINDS: tuple[str, ...] = (
    "sonar_miss",
    "sonar_phantom",
    "vision_fail",
    "vision_misread",
    "slip",
    "stall",
    "grasp_fail",
    "tow_slip",
    "loop_stall",
)


def _merged(base: RobotFaults, over: RobotFaults) -> RobotFaults:
    """base with every field that `over` sets away from the default."""
    changes = {k: getattr(over, k) for k in ROBOT_KEYS if getattr(over, k) != getattr(_PERFECT, k)}
    return msgspec.structs.replace(base, **changes) if changes else base


class RobotPhase(Struct, frozen=True, forbid_unknown_fields=True):
    """Robot faults from tick start on, in place of the plan's own (an operator's live change)."""

    start: Annotated[int, Meta(ge=0)]
    faults: RobotFaults = RobotFaults()
    creatures: dict[str, RobotFaults] = field(default_factory=dict)


class RobotPlan(RobotFaults, frozen=True, forbid_unknown_fields=True, omit_defaults=True):
    """Every creature's robot faults: one setting for all (the fields it inherits), overrides per creature,
    and live phases. A scenario writes it as ``[faults.robot]`` and ``[faults.robot.creatures.r2]``."""

    creatures: dict[str, RobotFaults] = field(default_factory=dict)
    phases: list[RobotPhase] = field(default_factory=list)

    @property
    def base(self) -> RobotFaults:
        """The setting for every creature, without the overrides and phases."""
        return RobotFaults(**{k: getattr(self, k) for k in ROBOT_KEYS})

    def of(self, creature: str, tick: int = 0) -> RobotFaults:
        """The faults of one creature at a tick: its phase's (or the plan's) setting with its own overrides."""
        if not self.creatures and not self.phases:
            return self
        base, own = self.base, self.creatures
        for phase in reversed(self.phases):
            if phase.start <= tick:
                base, own = phase.faults, phase.creatures
                break
        over = own.get(creature)
        return base if over is None else _merged(base, over)

    @property
    def is_empty(self) -> bool:
        return self.base == _PERFECT and all(f.is_empty for f in self.creatures.values()) and not self.phases

    def with_phase(self, phase: RobotPhase) -> RobotPlan:
        """The plan with its faults changed from phase.start on."""
        kept = [p for p in self.phases if p.start < phase.start]
        return msgspec.structs.replace(self, phases=[*kept, phase])

    def creatures_named(self) -> set[str]:
        """Every creature an override names (to check against the scenario)."""
        return set(self.creatures).union(*(p.creatures for p in self.phases))


# The most of each fault a robot may have and still be fair game for the co-op: a part that fails one time in
# ten or twenty (a grasp one in five), noise of a few units, a ranging bias of 1 %, short and rare stalls, and
# a tow that holds over a typical 50-tick haul more often than not. A task that fails within these (every
# one at once included) is a bug; past any of them the failure is fault-explained. The robustness curves
# (benchmarks/robot_curves.py) show where the co-op actually breaks, kind by kind: slower well before.
FAIR: dict[str, float] = {
    "sonar_miss": 0.05,
    "sonar_phantom": 0.02,
    "sonar_noise": 2.0,
    "vision_fail": 0.1,
    "vision_misread": 0.05,
    "vision_bias": 0.01,
    "vision_noise": 3.0,
    "slip": 0.1,
    "drift": 3.0,
    "stall": 0.02,
    "stall_ticks": 5,
    "grasp_fail": 0.2,
    "tow_slip": 0.02,
    "loop_stall": 0.02,
    "loop_stall_ticks": 2,
}


def fair_robot(f: RobotFaults) -> tuple[bool, str]:
    """Whether a setting is fair (every fault at most its FAIR level), and if not which one is over.

    A battery that runs flat is judged per task (it is fair until it happens: the world then stops the
    creature, as a kill). Stall lengths count only where stalls are drawn.
    """
    for kind, most in FAIR.items():
        if kind.endswith("_ticks") and not getattr(f, kind.removesuffix("_ticks")):
            continue
        value = abs(getattr(f, kind))
        if value > most:
            return False, f"{kind}={getattr(f, kind):g} (over the fair {most:g})"
    return True, ""


_U32 = float(2**32)
_NORMAL = NormalDist()


def robot_draw(seed: int, creature: str, inc: int, tick: int, kind: str, index: int = 0) -> float:
    """One uniform in [0, 1) for one robot-fault decision."""
    key = f"{seed}|{creature}|{inc}|{tick}|{kind}|{index}|robot".encode()
    (value,) = struct.unpack("<I", hashlib.blake2b(key, digest_size=4).digest())
    return float(value) / _U32


def robot_gauss(seed: int, creature: str, inc: int, tick: int, kind: str, index: int = 0) -> float:
    """One standard normal for one robot-fault magnitude (the inverse CDF of a draw: no hidden state)."""
    u = robot_draw(seed, creature, inc, tick, kind, index)
    return _NORMAL.inv_cdf(min(max(u, 1e-9), 1.0 - 1e-9))
