"""A campaign's grid: fault settings x seeds, each run with a stable key and the ``coop run`` line that makes it."""

from __future__ import annotations

import hashlib
import itertools
import json
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec

from protocol.errors import ScenarioError
from protocol.faults import FaultPlan
from protocol.notation import (
    check_names,
    format_probability,
    format_range,
    normal_kill,
    normal_kind,
    normal_partition,
    parse_kill,
    parse_kinds,
    parse_partition,
)
from protocol.robot_notation import normal_robot, parse_robot_specs
from protocol.scenario import Scenario

__all__ = [
    "Plan",
    "RunSpec",
    "Setting",
    "campaign_plan",
    "coop_run_argv",
    "fault_plan",
    "python_coop",
    "run_key",
    "scenario_digest",
    "scenario_ref",
]


@dataclass(frozen=True, slots=True)
class Setting:
    """One point of the fault grid: link faults, per-kind faults, and a schedule of partitions and kills.

    Partitions, kills and kinds are canonical specs (``protocol.notation``), so equal settings are equal.
    """

    loss: float = 0.0
    latency: tuple[int, int] = (1, 1)
    dup: float = 0.0
    partitions: tuple[str, ...] = ()
    kills: tuple[str, ...] = ()
    reorder: float = 0.0
    kinds: tuple[str, ...] = ()  # KIND:key=value,... faults one message kind has on top of the link's
    robot: tuple[str, ...] = ()  # [NAME:]key=value,... robot faults (protocol.robot_notation), canonical

    @property
    def label(self) -> str:
        """A short human name: ``loss=0.1 lat=1..3`` (defaults left out)."""
        parts = [f"loss={self.loss:g}", f"lat={format_range(*self.latency)}"]
        if self.dup:
            parts.append(f"dup={self.dup:g}")
        if self.reorder:
            parts.append(f"reorder={self.reorder:g}")
        parts += [f"kind={k}" for k in self.kinds]
        parts += [f"robot={r}" for r in self.robot]
        parts += [f"part={p}" for p in self.partitions]
        parts += [f"kill={k}" for k in self.kills]
        return " ".join(parts)

    def to_json(self) -> dict[str, Any]:
        """The setting as a JSON object, what run keys hash (reorder and kinds only when set, so a setting
        without them keeps the key it had before they existed)."""
        doc: dict[str, Any] = {
            "loss": self.loss,
            "latency": list(self.latency),
            "dup": self.dup,
            "partitions": list(self.partitions),
            "kills": list(self.kills),
        }
        if self.reorder:
            doc["reorder"] = self.reorder
        if self.kinds:
            doc["kinds"] = list(self.kinds)
        if self.robot:
            doc["robot"] = list(self.robot)
        return doc

    @property
    def fault_count(self) -> int:
        """How many separate faults the setting has (what shrinking reduces)."""
        return (
            int(self.loss > 0)
            + int(self.latency != (1, 1))
            + int(self.dup > 0)
            + int(self.reorder > 0)
            + len(self.kinds)
            + len(self.robot)
            + len(self.partitions)
            + len(self.kills)
        )


@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a campaign: which setting, which seed, and its key."""

    setting: Setting
    seed: int
    key: str
    index: int


@dataclass(frozen=True, slots=True)
class Plan:
    """Everything needed to run (and resume) a campaign."""

    scenario: str  # what `coop run` is given: a built-in name or an absolute path
    scenario_name: str
    scenario_digest: str
    settings: list[Setting]
    seeds: list[int]
    max_ticks: int | None = None
    runs: list[RunSpec] = field(default_factory=list)
    secure: str | None = None  # a `coop keys` folder: every run is a secure fleet (the same digests)


def scenario_ref(name_or_path: str) -> str:
    """What a run line names: a built-in stays a name, a file becomes an absolute path (runs from any folder)."""
    path = Path(name_or_path)
    if name_or_path.endswith(".toml") or path.exists():
        return str(path.resolve())
    return name_or_path


def scenario_digest(sc: Scenario) -> str:
    """What a plan keys its runs by: a hash of the resolved scenario (a worker checks it holds the same one)."""
    return hashlib.blake2b(msgspec.json.encode(sc), digest_size=6).hexdigest()


def run_key(scenario_digest: str, setting: Setting, seed: int, max_ticks: int | None) -> str:
    """A run's identity: the same scenario, faults, seed and tick limit give the same key (what --resume skips)."""
    doc = {"scenario": scenario_digest, "setting": setting.to_json(), "seed": seed, "max_ticks": max_ticks}
    return hashlib.blake2b(json.dumps(doc, sort_keys=True).encode(), digest_size=6).hexdigest()


def campaign_plan(
    scenario_arg: str,
    sc: Scenario,
    seeds: list[int],
    losses: list[float] | None = None,
    latencies: list[tuple[int, int]] | None = None,
    dups: list[float] | None = None,
    partitions: list[str] | None = None,
    kills: list[str] | None = None,
    max_ticks: int | None = None,
    reorders: list[float] | None = None,
    kinds: list[str] | None = None,
    robots: list[tuple[str, ...]] | None = None,
) -> Plan:
    """The cross product loss x latency x dup x reorder x robot faults (each defaulting to the scenario's own), x seeds.

    Every point has the same partitions, kills and per-kind faults (kinds: ``--kind`` specs, one per kind).
    Each robot point is a tuple of ``--robot`` specs (empty: the scenario's own robot faults).
    """
    parts = tuple(normal_partition(p) for p in partitions or [])
    ks = tuple(normal_kill(k) for k in kills or [])
    parse_kinds(kinds or [])  # refuses a bad spec, or a kind given twice, before anything runs
    kind_specs = tuple(normal_kind(k) for k in kinds or [])
    check_names([parse_partition(p) for p in parts], [parse_kill(k) for k in ks], (c.name for c in sc.creatures))
    if max_ticks is not None and max_ticks < 1:
        raise ScenarioError(f"--max-ticks: {max_ticks} must be >= 1")
    names = [c.name for c in sc.creatures]
    robot_points = [tuple(normal_robot(r) for r in point) for point in robots or [()]]
    for point in robot_points:
        parse_robot_specs(point, names=names)  # refuses a bad spec before anything runs
    settings = [
        Setting(
            loss=loss, latency=lat, dup=dup, partitions=parts, kills=ks, reorder=reorder, kinds=kind_specs, robot=robot
        )
        for loss, lat, dup, reorder, robot in itertools.product(
            losses if losses is not None else [sc.faults.loss],
            latencies if latencies is not None else [sc.faults.latency],
            dups if dups is not None else [sc.faults.dup],
            reorders if reorders is not None else [sc.faults.reorder],
            robot_points,
        )
    ]
    digest = scenario_digest(sc)
    runs = [
        RunSpec(s, seed, run_key(digest, s, seed, max_ticks), i)
        for i, (s, seed) in enumerate((s, seed) for s in settings for seed in seeds)
    ]
    return Plan(scenario_ref(scenario_arg), sc.name, digest, settings, seeds, max_ticks, runs)


def fault_plan(base: FaultPlan, s: Setting) -> FaultPlan:
    """The FaultPlan a run of this setting has: the scenario's plan with the setting's faults applied.

    A kind the setting names gets the setting's faults instead of the scenario's own for it (as ``coop run
    --kind`` does); the scenario's other kinds keep theirs.
    """
    return msgspec.structs.replace(
        base,
        loss=s.loss,
        latency=s.latency,
        dup=s.dup,
        reorder=s.reorder,
        kinds={**base.kinds, **parse_kinds(s.kinds)},
        partitions=[*base.partitions, *(parse_partition(p) for p in s.partitions)],
        kills=[*base.kills, *(parse_kill(k) for k in s.kills)],
        robot=parse_robot_specs(s.robot, base.robot) if s.robot else base.robot,
    )


def coop_run_argv(
    scenario: str,
    s: Setting,
    seed: int,
    max_ticks: int | None,
    trace: str | None = None,
    base: FaultPlan | None = None,
    secure: str | None = None,
) -> list[str]:
    """The options of ``coop run`` for one run; with base, link faults equal to the scenario's own are left out.

    Probabilities are spelled so that they read back exactly, so the run is the one the setting names.
    """
    argv = [scenario, "--seed", str(seed)]
    if base is None or s.loss != base.loss:
        argv += ["--loss", format_probability(s.loss)]
    if base is None or s.latency != tuple(base.latency):
        argv += ["--latency", format_range(*s.latency)]
    if base is None or s.dup != base.dup:
        argv += ["--dup", format_probability(s.dup)]
    if base is None or s.reorder != base.reorder:
        argv += ["--reorder", format_probability(s.reorder)]
    for k in s.kinds:
        argv += ["--kind", k]
    for r in s.robot:
        argv += ["--robot", r]
    for p in s.partitions:
        argv += ["--partition", p]
    for k in s.kills:
        argv += ["--kill", k]
    if max_ticks is not None:
        argv += ["--max-ticks", str(max_ticks)]
    # `coop run` records a trace by default; a campaign records one only when asked (--trace).
    argv += ["--trace", trace] if trace else ["--no-trace"]
    return [*argv, "--secure", secure] if secure else argv


def python_coop() -> list[str]:
    """How this interpreter runs the ``coop`` command."""
    return [sys.executable, "-m", "coop_actors"]
