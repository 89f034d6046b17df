"""The one-line fault grammar of ``coop run --partition/--kill`` and ``coop faults``.

partition  ``START..END:G1/G2[/G3...][:oneway]``, each group ``name,name,...``: the groups cannot hear
           each other for ticks START <= t < END (with ``oneway`` only what the first group sends is cut).
kill       ``CREATURE@TICK[+RESTART]``: SIGKILL the creature at TICK, restart it at tick RESTART (> TICK).
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from protocol.errors import ScenarioError
from protocol.faults import Kill, Partition

__all__ = [
    "GRAMMAR",
    "check_names",
    "format_kill",
    "format_partition",
    "normal_kill",
    "normal_partition",
    "parse_kill",
    "parse_partition",
    "parse_probability",
    "parse_range",
]

GRAMMAR = """fault specs:
  --partition START..END:G1/G2[/G3...][:oneway]   groups of comma-separated creature names that cannot hear
                                                  each other for ticks START <= t < END; with :oneway only
                                                  what the first group sends is cut (repeatable)
                                                  e.g. 0..400:b1,b2/r1,r2,r3   or   50..120:r3/b1,b2,r1,r2:oneway
  --kill CREATURE@TICK[+RESTART]                  SIGKILL the creature at TICK and, with +RESTART, start a new
                                                  incarnation at tick RESTART (repeatable)
                                                  e.g. r2@80   or   b1@100+180"""

_NAME = re.compile(r"^[A-Za-z0-9_-]{1,32}$")
_PARTITION = re.compile(r"^(\d+)\.\.(\d+):([^:]+)(?::(oneway))?$")
_KILL = re.compile(r"^([^@]+)@(\d+)(?:\+(\d+))?$")


def _name(text: str, where: str) -> str:
    if not _NAME.match(text):
        raise ScenarioError(f"{where}: {text!r} is not a creature name")
    return text


def parse_partition(spec: str) -> Partition:
    """``START..END:b1,b2/r1,r2[:oneway]`` as a Partition."""
    where = f"--partition {spec!r}"
    m = _PARTITION.match(spec.strip())
    if m is None:
        raise ScenarioError(f"{where}: expected START..END:G1/G2[:oneway], e.g. 0..400:b1,b2/r1,r2,r3")
    start, end = int(m.group(1)), int(m.group(2))
    if end <= start:
        raise ScenarioError(f"{where}: end {end} must come after start {start}")
    groups = [[_name(n, where) for n in g.split(",") if n] for g in m.group(3).split("/")]
    if len(groups) < 2 or any(not g for g in groups):
        raise ScenarioError(f"{where}: a partition needs at least two non-empty groups separated by '/'")
    names = [n for g in groups for n in g]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{where}: a creature is in two groups")
    return Partition(start=start, end=end, groups=groups, oneway=m.group(4) is not None)


def format_partition(p: Partition) -> str:
    """The spec string of a Partition (parse_partition's inverse)."""
    text = f"{p.start}..{p.end}:" + "/".join(",".join(g) for g in p.groups)
    return text + (":oneway" if p.oneway else "")


def parse_kill(spec: str) -> Kill:
    """``CREATURE@TICK[+RESTART]`` as a Kill."""
    where = f"--kill {spec!r}"
    m = _KILL.match(spec.strip())
    if m is None:
        raise ScenarioError(f"{where}: expected CREATURE@TICK[+RESTART], e.g. r2@80 or b1@100+180")
    tick = int(m.group(2))
    restart = int(m.group(3)) if m.group(3) is not None else None
    if tick < 1:
        raise ScenarioError(f"{where}: the tick must be >= 1")
    if restart is not None and restart <= tick:
        raise ScenarioError(f"{where}: restart {restart} must come after tick {tick}")
    return Kill(creature=_name(m.group(1), where), tick=tick, restart=restart)


def format_kill(k: Kill) -> str:
    """The spec string of a Kill (parse_kill's inverse)."""
    return f"{k.creature}@{k.tick}" + (f"+{k.restart}" if k.restart is not None else "")


def normal_partition(spec: str) -> str:
    """A partition spec in its canonical spelling."""
    return format_partition(parse_partition(spec))


def normal_kill(spec: str) -> str:
    """A kill spec in its canonical spelling."""
    return format_kill(parse_kill(spec))


def check_names(partitions: Iterable[Partition], kills: Iterable[Kill], names: Iterable[str]) -> None:
    """Raise naming the spec when a partition or kill names a creature the scenario does not have."""
    known = set(names)
    for p in partitions:
        for n in (n for g in p.groups for n in g):
            if n not in known:
                raise ScenarioError(f"--partition {format_partition(p)!r}: no creature named {n!r}")
    for k in kills:
        if k.creature not in known:
            raise ScenarioError(f"--kill {format_kill(k)!r}: no creature named {k.creature!r}")


def parse_range(text: str, what: str) -> tuple[int, int]:
    """``3`` or ``1..3`` as an inclusive (lo, hi) pair."""
    try:
        if ".." in text:
            a, b = text.split("..", 1)
            lo, hi = int(a), int(b)
        else:
            lo = hi = int(text)
    except ValueError:
        raise ScenarioError(f"{what}: {text!r} is not N or A..B") from None
    if lo < 1 or hi < lo:
        raise ScenarioError(f"{what}: {text!r} must be a non-empty range of ticks >= 1")
    return lo, hi


def parse_probability(text: str, what: str) -> float:
    """A probability in 0..1, or ScenarioError naming the option."""
    try:
        p = float(text)
    except ValueError:
        raise ScenarioError(f"{what}: {text!r} is not a number") from None
    if not 0.0 <= p <= 1.0:
        raise ScenarioError(f"{what}: {p} is outside 0..1")
    return p
