"""The text notations of the command line, one pure parser each; errors name the bad value and the option.

range        ``N`` or ``A..B``, both ends included; where a side may be left open also ``A..`` and ``..B``
list         comma-separated items of one notation, kept in order without repeats
probability  a number in 0..1
partition    ``START..END:G1/G2[/G3...][:oneway]``, each group ``name,name,...``: the groups cannot hear
             each other for ticks START <= t < END (with ``oneway`` only what the first group sends is cut)
kill         ``CREATURE@TICK[+RESTART]``: SIGKILL the creature at TICK, restart it at tick RESTART (> TICK)
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from typing import TypeVar

from protocol.errors import ScenarioError
from protocol.faults import Kill, Partition

__all__ = [
    "FAULT_GRAMMAR",
    "OPEN_END",
    "check_names",
    "format_kill",
    "format_partition",
    "format_range",
    "normal_kill",
    "normal_partition",
    "parse_kill",
    "parse_list",
    "parse_partition",
    "parse_probability",
    "parse_range",
    "parse_seeds",
]

FAULT_GRAMMAR = """fault specs:
  --partition START..END:G1/G2[/G3...][:oneway]   groups of comma-separated creature names that cannot hear
                                                  each other for ticks START <= t < END; with :oneway only
                                                  what the first group sends is cut (repeatable)
                                                  e.g. 0..400:b1,b2/r1,r2,r3   or   50..120:r3/b1,b2,r1,r2:oneway
  --kill CREATURE@TICK[+RESTART]                  SIGKILL the creature at TICK and, with +RESTART, start a new
                                                  incarnation at tick RESTART (repeatable)
                                                  e.g. r2@80   or   b1@100+180"""

# What an open upper end of a range stands for: the last tick a u32 holds.
OPEN_END = 2**32 - 1

_NAME = re.compile(r"^[A-Za-z0-9_-]{1,32}$")
_PARTITION = re.compile(r"^(\d+)\.\.(\d+):([^:]+)(?::(oneway))?$")
_KILL = re.compile(r"^([^@]+)@(\d+)(?:\+(\d+))?$")
T = TypeVar("T")


def parse_range(text: str, option: str, minimum: int | None = 1, open_ended: bool = False) -> tuple[int, int]:
    """``N`` or ``A..B`` as an inclusive (lo, hi) pair; with open_ended, ``A..`` and ``..B`` too."""
    try:
        if ".." in text:
            a, b = text.split("..", 1)
            lo = int(a) if a or not open_ended else (minimum or 0)
            hi = int(b) if b or not open_ended else OPEN_END
        else:
            lo = hi = int(text)
    except ValueError:
        raise ScenarioError(f"{option}: {text!r} is not N or A..B") from None
    if hi < lo:
        raise ScenarioError(f"{option}: {text!r} is an empty range")
    if minimum is not None and lo < minimum:
        raise ScenarioError(f"{option}: {text!r} starts below {minimum}")
    return lo, hi


def format_range(lo: int, hi: int) -> str:
    """The spelling parse_range reads back: ``N`` for one value, ``A..B`` for more."""
    return str(lo) if lo == hi else f"{lo}..{hi}"


def parse_list(text: str, option: str, item: Callable[[str, str], T]) -> list[T]:
    """``x,y,z`` as the items item(part, option) parses, in order and without repeats; blank parts are skipped."""
    out = [item(part.strip(), option) for part in text.split(",") if part.strip()]
    if not out:
        raise ScenarioError(f"{option}: {text!r} names no values")
    return list(dict.fromkeys(out))


def parse_seeds(text: str, option: str = "--seeds") -> list[int]:
    """``1..100``, ``1,5,9`` or ``1..3,10`` as seeds in order without repeats (a seed may be any integer)."""
    ranges = parse_list(text, option, lambda part, opt: parse_range(part, opt, minimum=None))
    return list(dict.fromkeys(seed for lo, hi in ranges for seed in range(lo, hi + 1)))


def parse_probability(text: str, option: str) -> float:
    """A probability in 0..1."""
    try:
        p = float(text)
    except ValueError:
        raise ScenarioError(f"{option}: {text!r} is not a number") from None
    if not 0.0 <= p <= 1.0:
        raise ScenarioError(f"{option}: {p} is outside 0..1")
    return p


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
