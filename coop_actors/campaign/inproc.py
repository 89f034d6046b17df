"""One run in this process: the world service's own World and each creature's own CreatureLoop, without a bus.

The lockstep is the fleet's: tick t's observation goes to every creature, each runs its budgeted loop,
every RF message sent at t is heard by all before t + 1 (the manifest guarantees that in a fleet), and
the world applies all acts at once. Same seed, same digest as ``coop run`` (an integration test holds
it to that); it exists so that experiments of hundreds of runs (``coop faults beacons``) take minutes.
Process faults need the launcher, so a plan with kills is refused.
"""

from __future__ import annotations

import time
from typing import Any, cast

from coop_actors.behaviours import persona_from_spec
from coop_actors.loop import CreatureLoop
from protocol.codec import observation_in, rf_codec
from protocol.errors import CoopError
from protocol.keys import Keys
from protocol.messages import Hello, RfMsg, Tick
from protocol.scenario import Scenario
from protocol.transport import RejectCounter
from world_service.service import World, WorldOptions

__all__ = ["run_inproc"]


class _NoBus:
    """What World needs of a bus: it keeps the last tick published and counts no rejects."""

    def __init__(self) -> None:
        self.rejects = RejectCounter()
        self.tick: Tick | None = None

    def put(self, key: str, msg: Any) -> int:
        if isinstance(msg, Tick):
            self.tick = msg
        return 0

    def has_subscribers(self, key: str) -> bool:
        return False


def run_inproc(sc: Scenario, seed: int) -> dict[str, Any]:
    """Run scenario sc with seed to its end in this process; returns the world's summary."""
    if sc.faults.kills:
        raise CoopError("an in-process run cannot kill processes: use a fleet (coop run) for kills")
    run_id = "inproc"
    bus = _NoBus()
    world = World(WorldOptions(run_id, seed, [], ""), sc, cast(Any, bus))
    keys = Keys(run_id)
    loops = {
        c.name: CreatureLoop(persona_from_spec(c, run_id, 1, seed), c.budget, sc.faults, seed) for c in sc.creatures
    }
    for c in sc.creatures:
        world.on_act(keys.act(c.name), Hello(run=run_id, sender=c.name, inc=1, seq=0, tick=0, kind=c.kind, pid=0))
    world.first_tick_at = time.monotonic()
    outcome = "max_ticks"
    while world.tick < sc.max_ticks:
        t = world.tick = world.state.tick + 1
        cmds = world._commands_for(t)
        world.acts = {}
        world._publish_tick(t, cmds, world.roster())
        tick = bus.tick
        assert tick is not None and tick.tick == t
        heard: list[RfMsg] = []
        for name in tick.roster:
            out = loops[name].step(tick, observation_in(tick, name), 0)
            heard.extend(rf_codec.decode(data, run_id) for _, data in out.rf)
            world.on_act(keys.act(name), out.act)
        for msg in heard:
            for loop in loops.values():
                loop.receive(msg)
        world._step(t)
        if world.finished:
            outcome = "done"
            break
    summary = world.summary(outcome)
    summary["processes"] = []
    summary["engine"] = "inproc"
    return summary
