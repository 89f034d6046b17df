"""The space maps' checkers: each creature's map rebuilt from its events and held to the radio and the world.

A map-guided creature tells every change of its map (``map_update``, ``map_forget``) and every path it
plans (``path_planned``). The checkers rebuild each incarnation's map from those events, in order, and
hold it to what went over the radio (nothing taken from a message never received, nothing taken
twice, nothing older over something newer), to its own ring (nothing kept that the ring said was not
there) and to its own paths (none through what it knew was there). A trim to fit the state budget
drops entries without an event, so an incarnation is checked only up to its first trim.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from coop_actors.audit.transcript import Transcript
from protocol.messages import Act, Event, LocateReply, MapReport, MsgId, RfMsg
from protocol.summary import Finding

__all__ = ["check_map_order", "check_map_paths", "check_map_provenance", "check_map_ring", "map_staleness", "walk"]


@dataclass(slots=True)
class Known:
    """One entry of a rebuilt map."""

    name: str | None
    x: int
    y: int
    r: int
    seen: int
    own: bool
    gone: bool = False


@dataclass(slots=True)
class Rebuilt:
    """One incarnation's map, as its events tell it."""

    named: dict[str, Known] = field(default_factory=dict)
    unnamed: list[Known] = field(default_factory=list)

    def present(self) -> list[Known]:
        return [k for k in self.named.values() if not k.gone] + self.unnamed

    def apply(self, e: Event) -> Known | None:
        """Apply one map event; returns the named entry it replaced (None: none, or not a named update)."""
        x, y = e.x or 0, e.y or 0
        if e.object is None:
            if e.kind == "map_update":
                self.unnamed.append(Known(None, x, y, e.size or 0, e.seen or e.tick, True))
            else:
                self.unnamed = [k for k in self.unnamed if (k.x, k.y) != (x, y)]
            return None
        if e.kind == "map_forget" and e.reason == "full":
            self.named.pop(e.object, None)
            return None
        old = self.named.get(e.object)
        gone = e.kind == "map_forget"
        self.named[e.object] = Known(e.object, x, y, e.size or 0, e.seen or e.tick, e.cause is None, gone)
        return old


def _map_events(act: Act) -> list[Event]:
    return [e for e in act.events if e.kind in ("map_update", "map_forget", "path_planned")]


Visit = Callable[[Act, Rebuilt, Event | None], None]


def walk(tr: Transcript, visit: Visit) -> dict[tuple[str, int], Rebuilt]:
    """Rebuild each incarnation's map act by act; `visit` sees each plan (with the map it was made on), then each act.

    An incarnation is followed up to its first trim to fit the state budget (a trim drops entries untold).
    Returns the maps as they ended.
    """
    maps: dict[tuple[str, int], Rebuilt] = {}
    trimmed: set[tuple[str, int]] = set()
    for act in tr.all_acts():
        key = (act.sender, act.inc)
        if key in trimmed or act.counters.state_trims > 0:
            trimmed.add(key)
            continue
        events = _map_events(act)
        if not events and key not in maps:
            continue
        m = maps.setdefault(key, Rebuilt())
        for e in events:
            if e.kind == "path_planned":
                visit(act, m, e)
            else:
                m.apply(e)
        visit(act, m, None)
    return {k: m for k, m in maps.items() if k not in trimmed}


def _loses(old: Known, seen: int, own: bool) -> bool:
    """Whether news seen at `seen` must not replace `old`: it is older, or as old and not the creature's own."""
    return old.seen > seen or (old.seen == seen and old.own and not own)


def _says(msg: RfMsg, e: Event) -> bool:
    """Whether a map event tells what its message said."""
    if isinstance(msg, LocateReply):
        return msg.found and msg.object == e.object and (msg.x, msg.y) == (e.x, e.y) and msg.tick == e.seen
    if isinstance(msg, MapReport):
        return msg.object == e.object and (msg.to_x, msg.to_y) == (e.x, e.y) and msg.seen == e.seen
    return False


def check_map_provenance(tr: Transcript) -> list[Finding]:
    """map_provenance: a map takes news only from a message its creature was handed, as it says, and once."""
    got = tr.deliveries()
    sent = tr.by_id()
    out: list[Finding] = []
    taken: set[tuple[str, int, MsgId]] = set()
    for act in tr.all_acts():
        for e in _map_events(act):
            if e.kind == "path_planned":
                continue
            cause = e.cause
            if cause is not None:
                ticks = got.get((act.sender, cause), [])
                msg = sent.get(cause)
                what = f"{act.sender} took {e.object} from {_name(cause)}"
                if not any(t <= act.tick for t in ticks):
                    out.append(_finding("map_provenance", act, f"{what}, never handed to it"))
                elif msg is None or not _says(msg, e):
                    out.append(_finding("map_provenance", act, f"{what}, and it says other than the message"))
                if (act.sender, act.inc, cause) in taken:
                    out.append(_finding("map_provenance", act, f"{what} into its map twice"))
                taken.add((act.sender, act.inc, cause))
    return out


def _mapped(tr: Transcript, name: str) -> bool:
    c = tr.scenario.creature(name)
    return c.kind == "retriever" and (c.navigation or tr.scenario.navigation) == "map"


def _news(msg: RfMsg | None) -> tuple[str, int] | None:
    """The object and seen tick a message tells a map of (None: it tells none)."""
    if isinstance(msg, LocateReply) and msg.found and msg.object is not None and msg.by is not None:
        return msg.object, msg.tick
    if isinstance(msg, MapReport):
        return msg.object, msg.seen
    return None


def check_map_order(tr: Transcript) -> list[Finding]:
    """map_order: newer news replaces older in a map, never the other way round, and none newer is refused."""
    sent = tr.by_id()
    out: list[Finding] = []
    maps: dict[tuple[str, int], Rebuilt] = {}
    deferred: dict[tuple[str, int], int] = {}
    trimmed: set[tuple[str, int]] = set()
    mapped = {c.name for c in tr.scenario.creatures if _mapped(tr, c.name)}
    for act in tr.all_acts():
        key = (act.sender, act.inc)
        if key in trimmed or act.counters.state_trims > 0 or act.sender not in mapped:
            trimmed.add(key)
            continue
        m = maps.setdefault(key, Rebuilt())
        waited = act.counters.inbox_deferred + act.counters.inbox_dropped
        handled_all = waited == deferred.get(key, 0)  # nothing handed this tick waits for a later one
        deferred[key] = waited
        for e in _map_events(act):
            if e.kind == "path_planned":
                continue
            old = m.apply(e)
            own = e.cause is None
            if old is not None and e.seen is not None and e.kind == "map_update" and _loses(old, e.seen, own):
                detail = f"{act.sender} put {e.object} seen at tick {e.seen} over what it knew from tick {old.seen}"
                out.append(_finding("map_order", act, detail))
        causes = {e.cause for e in act.events if e.cause is not None}
        for mid in act.delivered if handled_all else []:
            news = _news(sent.get(mid))
            if news is None or mid.sender == act.sender or mid in causes:
                continue
            name, seen = news
            held = m.named.get(name)  # after the act: news handled later in the tick may have beaten it
            if held is None or held.seen < seen:
                detail = f"{act.sender} refused {name} seen at tick {seen} ({_name(mid)}), newer than what it held"
                out.append(_finding("map_order", act, detail))
    return out


def check_map_ring(tr: Transcript) -> list[Finding]:
    """map_ring: a map keeps nothing where its creature's own ring, reaching past it, found nothing."""
    out: list[Finding] = []
    held: dict[str, str | None] = {}

    def visit(act: Act, m: Rebuilt, plan: Event | None) -> None:
        o = tr.obs.get((act.sender, act.tick))
        if plan is not None or o is None:
            return
        before, held[act.sender] = held.get(act.sender), o.holding
        spec = tr.scenario.creature(act.sender)
        reach = spec.range_factor * spec.radius
        ping = o.proximity
        for k in m.present():
            if k.name is not None and k.name in (o.holding, before):
                continue  # the ring is mounted to ignore the tow
            d = math.hypot(k.x - o.x, k.y - o.y)
            if d + 2 < reach and (ping is None or ping.distance > d + 2):
                what = k.name or f"an obstacle at ({k.x}, {k.y})"
                detail = f"{act.sender} kept {what} {d:.0f} away, where its ring found nothing"
                out.append(_finding("map_ring", act, detail))

    walk(tr, visit)
    return out


def check_map_paths(tr: Transcript) -> list[Finding]:
    """map_paths: a planned path never crosses an obstacle its creature's map held when it planned."""
    out: list[Finding] = []
    aims: dict[str, set[str]] = {}  # what each creature was sent for or identified: never its obstacle

    def visit(act: Act, m: Rebuilt, plan: Event | None) -> None:
        mine = aims.setdefault(act.sender, set())
        mine |= {e.object for e in act.events if e.kind in ("task_started", "task_adopted", "located") and e.object}
        o = tr.obs.get((act.sender, act.tick))
        if plan is None or not plan.path or o is None:
            return
        radius = tr.scenario.creature(act.sender).radius
        points = [(o.x, o.y), *((int(x), int(y)) for x, y in plan.path)]
        goal = points[-1]
        for k in m.present():
            if k.name is not None and (k.name in mine or k.name == o.holding):
                continue
            if min(_seg(a, b, (k.x, k.y)) for a, b in itertools.pairwise(points)) >= k.r - 1:
                continue
            if min(math.hypot(k.x - o.x, k.y - o.y), math.hypot(k.x - goal[0], k.y - goal[1])) < k.r + radius + 8:
                continue  # it stands where the creature is or goes: the planner leaves it to the ring and the arm
            what = k.name or f"an obstacle at ({k.x}, {k.y})"
            out.append(_finding("map_paths", act, f"{act.sender} planned a path through {what}"))

    walk(tr, visit)
    return out


def map_staleness(tr: Transcript) -> dict[str, float]:
    """The maps' named entries held to the world's history each time a map was used to plan a path.

    For each plan, each named entry the map held then: its error (how far the object truly was from
    where the map said, at that tick) and its age (ticks since it was seen there). Returns the median
    error and age, and the share of entries more than 20 units off (empty: no plan used a named entry).
    """
    errors: list[float] = []
    ages: list[int] = []

    def visit(act: Act, m: Rebuilt, plan: Event | None) -> None:
        frame = tr.frames.get(act.tick - 1) or tr.frames.get(act.tick)
        if plan is None or frame is None:
            return
        where = {o.name: (o.x, o.y) for o in frame.objects}
        for k in m.named.values():
            if not k.gone and k.name in where:
                wx, wy = where[k.name]
                errors.append(math.hypot(wx - k.x, wy - k.y))
                ages.append(act.tick - k.seen)

    walk(tr, visit)
    if not errors:
        return {}
    errors.sort()
    ages.sort()
    return {
        "entries": float(len(errors)),
        "median_error": round(errors[len(errors) // 2], 1),
        "stale_share": round(sum(1 for e in errors if e > 20) / len(errors), 3),
        "median_age": float(ages[len(ages) // 2]),
    }


def _seg(a: tuple[int, ...], b: tuple[int, ...], c: tuple[int, int]) -> float:
    dx, dy = b[0] - a[0], b[1] - a[1]
    ll = dx * dx + dy * dy
    t = 0.0 if ll == 0 else max(0.0, min(1.0, ((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / ll))
    return math.hypot(a[0] + t * dx - c[0], a[1] + t * dy - c[1])


def _name(mid: MsgId) -> str:
    return f"{mid.sender}#{mid.inc}:{mid.seq}"


def _finding(checker: str, act: Act, detail: str) -> Finding:
    return Finding(checker, act.tick, detail, creatures=[act.sender])
