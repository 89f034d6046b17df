"""The text notations of the command line, one pure parser each; errors name the bad value and the option.

range        ``N`` or ``A..B``, both ends included; where a side may be left open also ``A..`` and ``..B``
list         comma-separated items of one notation, kept in order without repeats
probability  a number in 0..1
partition    ``START..END:G1/G2[/G3...][:oneway]``, each group ``name,name,...``: the groups cannot hear
             each other for ticks START <= t < END (with ``oneway`` only what the first group sends is cut)
kill         ``CREATURE@TICK[+RESTART]``: SIGKILL the creature at TICK, restart it at tick RESTART (> TICK)
kind         ``KIND:key=value[,key=value...]``, keys ``loss``, ``dup``, ``reorder`` (probabilities) and
             ``latency`` (a range ``A..B``): faults one RF message kind has on top of every link's
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from typing import Any, TypeVar

from protocol.errors import ScenarioError
from protocol.faults import MAX_LATENCY, RF_KINDS, Kill, LinkFaults, Partition
from protocol.radio import Radio

__all__ = [
    "FAULT_GRAMMAR",
    "OPEN_END",
    "check_names",
    "format_kill",
    "format_kind",
    "format_partition",
    "format_probability",
    "format_radio",
    "format_range",
    "normal_kill",
    "normal_kind",
    "normal_partition",
    "parse_groups",
    "parse_kill",
    "parse_kind",
    "parse_kinds",
    "parse_link_faults",
    "parse_list",
    "parse_partition",
    "parse_positive",
    "parse_probability",
    "parse_radio",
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
                                                  e.g. r2@80   or   b1@100+180
  --kind KIND:key=value[,key=value...]            faults one RF message kind has on top of every link's: keys
                                                  loss, dup, reorder (0..1) and latency (A..B); probabilities
                                                  combine as 1-(1-a)(1-b), latency takes the slower end of each
                                                  (repeatable, one per kind; kinds: chirp, locate_req,
                                                  locate_reply, help_req, help_claim, help_confirm,
                                                  help_progress, help_done, help_cancel)
                                                  e.g. help_req:loss=0.5   or   locate_reply:latency=2..6,dup=0.1"""

# What an open upper end of a range stands for: the last tick a u32 holds.
OPEN_END = 2**32 - 1

_NAME = re.compile(r"^[A-Za-z0-9_-]{1,32}$")
_PARTITION = re.compile(r"^(\d+)\.\.(\d+):([^:]+)(?::(oneway))?$")
_KILL = re.compile(r"^([^@]+)@(\d+)(?:\+(\d+))?$")
_KIND_KEYS = ("loss", "latency", "dup", "reorder")  # also the order format_kind writes them in
T = TypeVar("T")


def parse_range(
    text: str, option: str, minimum: int | None = 1, open_ended: bool = False, maximum: int | None = None
) -> tuple[int, int]:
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
    if maximum is not None and hi > maximum:
        raise ScenarioError(f"{option}: {text!r} ends above {maximum}")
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


def parse_positive(text: str, option: str, maximum: float = 100_000.0) -> float:
    """A number above 0 and at most `maximum`."""
    try:
        v = float(text)
    except ValueError:
        raise ScenarioError(f"{option}: {text!r} is not a number") from None
    if not 0.0 < v <= maximum:
        raise ScenarioError(f"{option}: {v:g} is outside (0, {maximum:g}]")
    return v


def format_probability(p: float) -> str:
    """The shortest spelling of a probability that parse_probability reads back exactly."""
    short = f"{p:g}"
    return short if float(short) == p else repr(p)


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
    return Partition(start=start, end=end, groups=_groups(m.group(3), where), oneway=m.group(4) is not None)


def _groups(text: str, where: str) -> list[list[str]]:
    groups = [[_name(n, where) for n in g.split(",") if n] for g in text.split("/")]
    if len(groups) < 2 or any(not g for g in groups):
        raise ScenarioError(f"{where}: a partition needs at least two non-empty groups separated by '/'")
    names = [n for g in groups for n in g]
    if len(set(names)) != len(names):
        raise ScenarioError(f"{where}: a creature is in two groups")
    return groups


def parse_groups(spec: str, option: str = "partition") -> tuple[list[list[str]], bool]:
    """``b1,b2/r1,r2[:oneway]``, a live partition's groups, as (groups, oneway)."""
    text = spec.strip()
    oneway = text.endswith(":oneway")
    return _groups(text.removesuffix(":oneway"), f"{option} {spec!r}"), oneway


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


def key_values(body: str, where: str, keys: Iterable[str], example: str, known: str) -> list[tuple[str, str]]:
    """``key=value[,key=value...]`` as (key, value) pairs, each key one of keys (known: how to name them)."""
    allowed = set(keys)
    parts = [p.strip() for p in body.split(",") if p.strip()]
    if not parts:
        raise ScenarioError(f"{where}: names no faults, e.g. {example}")
    pairs = []
    for part in parts:
        key, eq, value = (s.strip() for s in part.partition("="))
        if not eq:
            raise ScenarioError(f"{where}: {part!r} is not key=value")
        if key not in allowed:
            raise ScenarioError(f"{where}: {key!r} is not {known}")
        pairs.append((key, value))
    return pairs


def parse_kind(spec: str) -> tuple[str, LinkFaults]:
    """``KIND:key=value[,key=value...]`` as the kind and the LinkFaults it adds (keys left out: no fault)."""
    where = f"--kind {spec!r}"
    kind, colon, rest = spec.strip().partition(":")
    if not colon or not kind:
        raise ScenarioError(f"{where}: expected KIND:key=value[,key=value], e.g. help_req:loss=0.5")
    if kind not in RF_KINDS:
        raise ScenarioError(f"{where}: {kind!r} is not an RF message kind ({', '.join(RF_KINDS)})")
    seen: set[str] = set()
    probabilities: dict[str, float] = {}
    latency = (1, 1)
    for key, value in key_values(rest, where, _KIND_KEYS, f"{kind}:loss=0.5", f"one of {', '.join(_KIND_KEYS)}"):
        if key in seen:
            raise ScenarioError(f"{where}: {key} is given twice")
        seen.add(key)
        if key == "latency":
            latency = parse_range(value, f"{where} latency", maximum=MAX_LATENCY)
        else:
            probabilities[key] = parse_probability(value, f"{where} {key}")
    return kind, LinkFaults(
        loss=probabilities.get("loss", 0.0),
        latency=latency,
        dup=probabilities.get("dup", 0.0),
        reorder=probabilities.get("reorder", 0.0),
    )


def format_kind(kind: str, link: LinkFaults) -> str:
    """The spec string of a kind's faults (parse_kind's inverse); defaults are left out, but one key stays."""
    parts = [] if link.loss == 0.0 else [f"loss={format_probability(link.loss)}"]
    if link.latency != (1, 1):
        parts.append(f"latency={format_range(*link.latency)}")
    parts += [f"{k}={format_probability(v)}" for k, v in (("dup", link.dup), ("reorder", link.reorder)) if v != 0.0]
    return f"{kind}:{','.join(parts) or 'loss=0'}"


def normal_kind(spec: str) -> str:
    """A kind spec in its canonical spelling."""
    return format_kind(*parse_kind(spec))


def parse_kinds(specs: Iterable[str]) -> dict[str, LinkFaults]:
    """Several kind specs as FaultPlan.kinds; a kind may be given once."""
    out: dict[str, LinkFaults] = {}
    for spec in specs:
        kind, link = parse_kind(spec)
        if kind in out:
            raise ScenarioError(f"--kind {spec!r}: {kind} is given twice (put all its faults in one --kind)")
        out[kind] = link
    return out


def parse_radio(spec: str, option: str = "--radio") -> Radio:
    """``RANGE[:CERTAIN][:linear|log][:walls=W]`` as a Radio, e.g. ``400:200`` or ``500:150:log:walls=0.3``."""
    where = f"{option} {spec!r}"
    parts = [p.strip() for p in spec.split(":")]
    if not parts[0]:
        raise ScenarioError(f"{where}: expected RANGE[:CERTAIN][:linear|log][:walls=W], e.g. 400:200")
    rng = parse_positive(parts[0], f"{where} range")
    certain, model, walls = 0.0, "linear", 0.0
    for part in parts[1:]:
        if part in ("linear", "log"):
            model = part
        elif part.startswith("walls="):
            walls = parse_probability(part.removeprefix("walls="), f"{where} walls")
        else:
            try:
                certain = float(part)
            except ValueError:
                raise ScenarioError(f"{where}: {part!r} is not a distance, linear, log or walls=W") from None
            if not 0.0 <= certain <= rng:
                raise ScenarioError(f"{where}: certain delivery within {certain:g} must be in 0..{rng:g}")
    return Radio(range=rng, certain=certain, model=model, wall_loss=walls)  # type: ignore[arg-type]


def format_radio(r: Radio) -> str:
    """The spec string of a Radio (parse_radio's inverse)."""
    spec = f"{r.range:g}:{r.certain:g}:{r.model}"
    return spec + (f":walls={format_probability(r.wall_loss)}" if r.wall_loss else "")


def parse_link_faults(loss: str, latency: str, dup: str, reorder: str, prefix: str = "") -> dict[str, Any]:
    """Every link's faults as an operator gives them live (an empty value: none of that fault), as SetFaults fields."""
    lo, hi = parse_range(latency, f"{prefix}latency", maximum=1000) if latency else (1, 1)
    p = {
        k: parse_probability(v, f"{prefix}{k}") if v else 0.0
        for k, v in (("loss", loss), ("dup", dup), ("reorder", reorder))
    }
    return {**p, "latency_lo": lo, "latency_hi": hi}
