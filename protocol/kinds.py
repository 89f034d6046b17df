"""The fixed vocabularies of the wire: what a creature can be, and what can happen in a run."""

from __future__ import annotations

from typing import Literal, get_args

__all__ = ["CREATURE_KINDS", "EVENT_KINDS", "RETIRED_EVENT_KINDS", "CreatureKind", "EventKind"]

# The paper's three creatures: a beacon sees far and stays put, a retriever has a ring and an arm,
# a wanderer is the minimal round creature that only chirps.
CreatureKind = Literal["beacon", "retriever", "wanderer"]

EventKind = Literal[
    # a creature's task, from its own brain
    "task_started",
    "task_done",
    "task_failed",  # retired: the paper's plan never gives up; still read in older traces
    "command_ignored",
    "located",
    "locate_failed",
    "arrived",
    "stuck",
    "brain_error",
    # :help-with obstacle, both sides
    "help_requested",
    "help_claimed",
    "help_received",
    "help_withdrawn",
    "help_timeout",
    "help_done",
    # an operator task carried on by a peer when its carrier fell silent (the handover protocol)
    "task_adopted",
    "task_yielded",
    # the world's physics
    "grasped",
    "grasp_refused",
    "released",
    "encounter",
    # the world's lifecycle of creatures and objects
    "died",
    "killed",
    "restarted",
    "slept",
    "woke",
    "intervention",
    "faults_changed",  # an operator changed the faults live (reason: what they are now)
    "robot_fault",  # the world made a creature's hardware fail (reason: the kind, protocol.robot)
    "late_act",  # an act reached the world after its tick (hops: the ticks it lagged)
    "uplink_held",  # the operator's link holds a command to a creature (reason: its tag; hops: the ticks it waits)
    "paused",  # the operator paused the whole co-op after this tick
    "resumed",  # ... and let it continue
    # a space map (navigation = "map"): an entry taken or changed, one forgotten, a path planned
    "map_update",  # object (None: an unnamed obstacle), x, y; reason: where from; by: who saw it
    "map_forget",  # object or x, y; reason: why (contradicted by the ring, reported moved)
    "path_planned",  # x, y: the goal; hops: the waypoints; the path itself in `path`
    # only the synthetic traces that load-test the trace tools tell these
    "help_confirmed",
    "unstuck",
    "detour",
]

# The same sets as values, read off the Literals so that each is written once.
CREATURE_KINDS: tuple[CreatureKind, ...] = get_args(CreatureKind)
EVENT_KINDS: tuple[EventKind, ...] = get_args(EventKind)

RETIRED_EVENT_KINDS: frozenset[EventKind] = frozenset({"task_failed"})
"""Kinds no code writes any more, kept so that traces recorded before can still be read."""
