"""Planted bugs: each a one-line edit of one function of the co-op, the world or the loop, applied while a run goes.

A mutant is applied by recompiling the named function from its source with the edit made, so
it is the same kind of mistake a person would make in that line. The edit must match the source
exactly once: a refactor that moves the line makes the mutant fail loudly, never silently pass.
A mutant of a constant (``module:NAME``) changes its value as written, in every module of the
package that imported it; the old value must be the one the code has.
"""

from __future__ import annotations
import __future__

import ast
import importlib
import inspect
import pkgutil
import textwrap
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

__all__ = ["MUTANTS", "Mutant"]


@dataclass(frozen=True, slots=True)
class Mutant:
    """One planted bug: where, the edit, and the checker that should catch it."""

    name: str
    where: str  # "module:function" or "module:Class.method"
    old: str
    new: str
    checker: str
    why: str
    grid: str = "co-op"  # the grid it is hunted on: "co-op" (the paper's creatures) or "maps" (navigation = "map")

    @contextmanager
    def applied(self) -> Iterator[None]:
        """Swap the mutated function in for the duration of the block."""
        module_name, qual = self.where.split(":")
        module = importlib.import_module(module_name)
        owner: Any = module
        *path, attr = qual.split(".")
        for part in path:
            owner = getattr(owner, part)
        original = getattr(owner, attr)
        if not callable(original):
            with self._constant(module_name, attr, original):
                yield
            return
        source = textwrap.dedent(inspect.getsource(original))
        if source.count(self.old) != 1:
            raise AssertionError(f"mutant {self.name}: {self.old!r} is not in {self.where} exactly once")
        code = compile(
            source.replace(self.old, self.new),
            f"<mutant {self.name}>",
            "exec",
            flags=__future__.annotations.compiler_flag,
            dont_inherit=True,
        )
        scope: dict[str, Any] = {}
        exec(code, module.__dict__, scope)
        setattr(owner, attr, scope[attr])
        try:
            yield
        finally:
            setattr(owner, attr, original)

    @contextmanager
    def _constant(self, module_name: str, attr: str, original: object) -> Iterator[None]:
        """Give a constant its new value wherever its package imported it (``from ... import NAME``)."""
        if repr(original) != self.old:
            raise AssertionError(f"mutant {self.name}: {module_name}.{attr} is {original!r}, not {self.old}")
        package = importlib.import_module(module_name.rpartition(".")[0])
        names = [m.name for m in pkgutil.iter_modules(package.__path__, package.__name__ + ".")]
        holders = [mod for mod in map(importlib.import_module, names) if vars(mod).get(attr, None) == original]
        value = ast.literal_eval(self.new)
        for mod in holders:
            setattr(mod, attr, value)
        try:
            yield
        finally:
            for mod in holders:
                setattr(mod, attr, original)


MUTANTS: tuple[Mutant, ...] = (
    Mutant(
        "help_confirms_every_claimer",
        "coop_actors.behaviours.help:on_claim",
        "if r.helper is None:",
        "if True:",
        "help",
        "help arbitration: the requester confirms each claimer instead of the first one",
    ),
    Mutant(
        "helper_ignores_whom_confirm_names",
        "coop_actors.behaviours.help:on_confirm",
        "if msg.helper != ctx.me:\n        return",
        "if False:\n        return",
        "help",
        "help arbitration: a claimer starts helping on any confirm of its episode, even one naming another",
    ),
    Mutant(
        "helper_ignores_requester_gone",
        "coop_actors.behaviours.help:maintain",
        "if task.helping not in ctx.roster:",
        "if False:",
        "incarnations",
        "incarnations: a helper keeps helping a requester that died, into its next incarnation",
    ),
    Mutant(
        "locate_forgets_visited",
        "coop_actors.behaviours.locate:next_hop",
        "order = [n for n in names[i + 1 :] + names[:i] if n not in visited]",
        "order = [n for n in names[i + 1 :] + names[:i]]",
        "locate",
        "locate loop-freedom: the next hop is the next creature in the roster, visited or not",
    ),
    Mutant(
        "locate_answers_the_origin",
        "coop_actors.behaviours.locate:_finish",
        "to=relay.upstream,",
        "to=relay.origin,",
        "locate",
        "locate: a relay answers the thread's origin directly instead of the hop that asked it",
    ),
    Mutant(
        "locate_retries_every_tick",
        "coop_actors.behaviours.locate:maintain",
        "ctx.now - relay.sent_tick < HOP_TIMEOUT",
        "ctx.now - relay.sent_tick < 1",
        "locate",
        "retries: a hop is asked again every tick instead of after its timeout",
    ),
    Mutant(
        "brain_handles_duplicates",
        "coop_actors.behaviours.brain:_handle_inbox",
        "if mid in seen:",
        "if False:",
        "duplicates",
        "duplicate handling: a second copy of a message is handled like the first",
    ),
    Mutant(
        "help_skips_duplicate_suppression",
        "coop_actors.behaviours.brain:_handle_inbox",
        "if mid in seen:",
        "if mid in seen and isinstance(msg, LocateRequest | LocateReply):",
        "duplicates",
        "duplicate handling: only the locate chain's copies are suppressed; a copy of a help claim is confirmed again",
    ),
    Mutant(
        "done_when_grasped",
        "coop_actors.behaviours.retrieval:_retrieve",
        "if task.grasped and turned and distance(ctx.xy, task.old) < RETRIEVE_SPEED:",
        "if task.grasped:",
        "tasks",
        "task completion: a retrieve is reported done as soon as the object is grasped",
    ),
    Mutant(
        "move_done_without_going",
        "coop_actors.behaviours.retrieval:_directed_move",
        'if task.phase == "out" and task.goal is not None:',
        "if False:",
        "tasks",
        "task completion: a directed move skips its way out and reports done at home",
    ),
    Mutant(
        "grasp_takes_held_objects",
        "world_service.physics:_arms",
        'elif o.held_by is not None and not paper:\n            reason = "usurped"',
        'elif False:\n            reason = "usurped"',
        "objects",
        "grasp arbitration: the world lets a creature grasp an object another one holds",
    ),
    Mutant(
        "done_within_arms_length",
        "coop_actors.behaviours.retrieval:_retrieve",
        "if task.grasped and turned and distance(ctx.xy, task.old) < RETRIEVE_SPEED:",
        "if task.grasped and turned and distance(ctx.xy, task.old) < ctx.p.arm_length:",
        "tasks",
        "task completion: Table 2's row 1 tests home against the arm's length instead of retrieve-speed",
    ),
    Mutant(
        "retrieve_speed_drifts",
        "coop_actors.behaviours.tunables:RETRIEVE_SPEED",
        "5.0",
        "8.0",
        "tasks",
        "the brain's retrieve-speed is 8 instead of the paper's normal speed 5: a task is done short of home",
    ),
    Mutant(
        "hop_timeout_drifts",
        "coop_actors.behaviours.tunables:HOP_TIMEOUT",
        "12",
        "8",
        "locate",
        "the brain gives a locate hop 8 ticks to answer, fewer than a fair hop may take: two forwards outstanding",
    ),
    Mutant(
        "ring_blind_to_polygons",
        "world_service.sensing:proximity",
        "if len(cyl) < len(near):",
        "if False:",
        "sensing",
        "proximity ring: blocks and triangles cast no echo",
    ),
    Mutant(
        "loop_decides_by_tick",
        "coop_actors.loop:CreatureLoop._decide",
        "msg.sender, msg.inc, msg.seq, me, msg.tick, loss)",
        "msg.sender, msg.inc, msg.tick, me, msg.tick, loss)",
        "rf_ledger",
        "the injector's receiver draws its decision from the message's tick instead of its seq",
    ),
    Mutant(
        "loop_keeps_one_copy",
        "coop_actors.loop:CreatureLoop._decide",
        "for copy, due in enumerate(d.due):",
        "for copy, due in enumerate(d.due[:1]):",
        "rf_ledger",
        "the injector's receiver delivers a duplicated message once",
    ),
    Mutant(
        "restart_keeps_the_rf_count",
        "world_service.lockstep:WorldCore.restarting",
        "m.rf_count = 0",
        "m.rf_count = m.rf_count",
        "lockstep",
        "incarnations: after a restart the manifest still counts the old incarnation's messages",
    ),
    Mutant(
        "tow_passes_through_obstacles",
        "world_service.physics:_largest_fraction",
        "for p in unit.parts:\n        for s in statics:",
        "for p in unit.parts[:1]:\n        for s in statics:",
        "tow",
        "tow contact: only the holder's body is stopped by obstacles; the object it tows goes through them",
    ),
    Mutant(
        "late_act_applied",
        "world_service.lockstep:WorldCore.on_act",
        "if msg.tick == self.tick:",
        "if msg.tick <= self.tick:",
        "late_acts",
        "late acts: an act that comes after its tick's deadline moves its creature in the tick it came in",
    ),
    Mutant(
        "loop_stall_ends_early",
        "coop_actors.loop:CreatureLoop.step",
        "act, t + stall, None",
        "act, t + stall - 1, None",
        "late_acts",
        "stall handling: a stalled loop acts again one tick before the stall the world drew has ended",
    ),
    Mutant(
        "sense_faults_told_once_a_tick",
        "world_service.robot:RobotWorld.sense",
        "told.extend(faults)",
        "told.extend(faults[:1])",
        "robot_ledger",
        "robot-fault bookkeeping: of a tick's sensor faults on one creature, only the first is told",
    ),
    Mutant(
        "arm_faults_untold",
        "world_service.robot:act_faults",
        "events.extend(moved + armed)",
        "events.extend(moved)",
        "robot_ledger",
        "robot-fault bookkeeping: a failed grasp or a slipped tow happens but is never told",
    ),
    Mutant(
        "battery_ignores_tow",
        "world_service.robot:drain",
        "level -= moved * (2.0 if b1.holding is not None else 1.0)",
        "level -= moved",
        "power",
        "battery accounting: towing costs no more charge than driving alone",
    ),
    Mutant(
        "nobody_adopts_in_time",
        "coop_actors.behaviours.tunables:NOTE_SILENCE",
        "40",
        "400",
        "handover",
        "handover: a free retriever waits 400 ticks of silence before it carries on a dead carrier's task",
    ),
    Mutant(
        "vision_sees_through_creatures",
        "world_service.sensing:_sight_blockers",
        "others = [i for n, i in bs.index.items() if n != me]",
        "others = []",
        "vision",
        "vision occlusion: a creature standing in the line of sight no longer blocks it",
    ),
    Mutant(
        "map_takes_older_news",
        "coop_actors.behaviours.spacemap:_older",
        "return old.seen > new.seen or",
        "return old.seen < new.seen or",
        "map_order",
        "map merge order: a map takes news seen before what it holds, and refuses newer news",
        grid="maps",
    ),
    Mutant(
        "map_ring_reach_is_the_body",
        "coop_actors.behaviours.spacemap:feed_ring",
        "reach = ctx.p.range_factor * ctx.p.radius",
        "reach = ctx.p.radius",
        "map_ring",
        "stale entries: the ring is taken to reach only the body's radius, so what it finds gone beyond stays mapped",
        grid="maps",
    ),
    Mutant(
        "map_path_tests_only_its_waypoints",
        "coop_actors.behaviours.navigate:_visible",
        "t = np.clip((d @ rel.T) / ll[:, None], 0.0, 1.0)",
        "t = np.clip((d @ rel.T) / ll[:, None], 1.0, 1.0)",
        "map_paths",
        "planning: a leg is tested for obstacles only at the waypoint it ends on, not along its length",
        grid="maps",
    ),
    Mutant(
        "map_takes_every_copy",
        "coop_actors.behaviours.brain:_handle_inbox",
        "if mid in seen:",
        "if mid in seen and not mapped:",
        "map_provenance",
        "a report applied twice: a map-guided creature handles every duplicated copy, not only the first",
        grid="maps",
    ),
)
