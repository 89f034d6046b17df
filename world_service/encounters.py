"""Encounters: which pairs of creatures come within each other's ring after a tick's move."""

from __future__ import annotations

import numpy as np

from protocol.messages import Event
from world_service.geometry import SCALAR_BODIES, hypot_np, near_pairs
from world_service.state import Body, WorldState

__all__ = ["meetings"]


def meetings(state: WorldState, bodies: dict[str, Body], tick: int) -> tuple[tuple[tuple[str, str], ...], list[Event]]:
    """Every pair whose rings would register each other after the move, and an encounter event for each new one."""
    alive = [bodies[b.name] for b in state.bodies if b.alive]
    if len(alive) < 2:
        return (), []
    if len(alive) <= SCALAR_BODIES:
        found = [
            (a.name, b.name)
            for i, a in enumerate(alive)
            for b in alive[i + 1 :]
            if hypot_np(a.x - b.x, a.y - b.y)
            <= max(a.range_factor * a.radius + b.radius, b.range_factor * b.radius + a.radius)
        ]
        return _met(state, tuple(sorted(found)), tick)
    xy = np.array([(b.x, b.y) for b in alive])
    reach = np.array([b.range_factor * b.radius for b in alive])
    r = np.array([b.radius for b in alive])
    ii, jj = near_pairs(xy, float(reach.max() + r.max()))
    # An encounter is what a ring would register: one body's rim within the other's sensing range.
    near = np.nonzero(np.hypot(*(xy[ii] - xy[jj]).T) <= np.maximum(reach[ii] + r[jj], reach[jj] + r[ii]))[0]
    ii, jj = ii[near], jj[near]
    # Bodies are sorted by name, so i < j already gives each pair in name order.
    return _met(
        state,
        tuple(sorted((alive[i].name, alive[j].name) for i, j in zip(ii.tolist(), jj.tolist(), strict=True))),
        tick,
    )


def _met(
    state: WorldState, pairs: tuple[tuple[str, str], ...], tick: int
) -> tuple[tuple[tuple[str, str], ...], list[Event]]:
    """The pairs that meet now, and an encounter event for each that did not a tick before."""
    before = set(state.encounters)
    events = [Event(tick=tick, kind="encounter", creature=a, other=b) for a, b in pairs if (a, b) not in before]
    return pairs, events
