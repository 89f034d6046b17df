"""What the radio's range kept from whom: the copies a ranged medium never carried, recomputed from the frames.

With a range, a message goes only to the creatures that could hear its sender at its send tick, so a
creature out of range never receives it and its injector never decides it. These pairs are a pure
function of the frames (the links of each tick come from the poses before it), so the trace tools
recompute them and report them as ``out_of_range``, beside the decisions the injectors traced.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

from coop_actors.trace.load import frames
from coop_actors.trace.reader import TraceReader
from protocol.messages import RfMsg
from protocol.scenario import parse_scenario
from world_service.frames import links_before

__all__ = ["out_of_range"]


def out_of_range(
    reader: TraceReader, meta: Any, rf: dict[str, RfMsg], until: int | None = None
) -> Iterator[tuple[RfMsg, str]]:
    """(message, receiver) for every creature alive at a message's send tick that could not hear its sender."""
    plan = meta.faults if meta.scenario_data else None
    if plan is None or not plan.radio.on:
        return
    scenario = parse_scenario(meta.scenario_data)
    by_tick: dict[int, list[RfMsg]] = {}
    for m in rf.values():
        if until is None or m.tick <= until:
            by_tick.setdefault(m.tick, []).append(m)
    if not by_tick:
        return
    last = max(by_tick)
    before = None  # the frame before `tick`: the world its links are computed from
    tick = 1
    for _t, frame in frames(reader, (0, last)):
        while tick <= frame.tick:
            yield from _cut(plan, before, scenario, by_tick.get(tick, []))
            tick += 1
        before = frame
    while tick <= last:
        yield from _cut(plan, before, scenario, by_tick.get(tick, []))
        tick += 1


def _cut(plan: Any, before: Any, scenario: Any, msgs: list[RfMsg]) -> Iterator[tuple[RfMsg, str]]:
    if not msgs:
        return
    links = links_before(plan.radio, before, scenario)
    for m in sorted(msgs, key=lambda m: (m.sender, m.inc, m.seq)):
        hears = {link.sender for link in links.get(m.sender, ())}
        for receiver in sorted(links):
            if receiver != m.sender and receiver not in hears:
                yield m, receiver
