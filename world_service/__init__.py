"""The world: geometry, physics and sensing as pure functions, the lockstep core, and the service shell.

Exported here: the pure core, the lockstep core ``WorldCore`` (no clock, bus or log) and its one
tick loop ``run_lockstep`` (on an injected clock). The process shell is ``world_service.service``
(it needs Zenoh), so importing this package opens no session and starts no thread.
"""

from world_service.checkers import RfLedger, Violation, safety_violations
from world_service.driver import LockstepPort, Pacing, Stop, run_lockstep
from world_service.geometry import cc_radius, object_geometry
from world_service.interventions import InterventionError, apply_intervention, check_command_target
from world_service.lockstep import WorldCore
from world_service.physics import step
from world_service.sensing import identify_at, locate, observe, proximity
from world_service.state import (
    Body,
    BodyKind,
    Obj,
    Shape,
    WorldState,
    body,
    find_body,
    find_obj,
    initial_state,
    obj,
    replace_bodies,
    replace_body,
    replace_obj,
    replace_objects,
    set_alive,
    with_object,
    without_object,
)

__all__ = [
    "Body",
    "BodyKind",
    "InterventionError",
    "LockstepPort",
    "Obj",
    "Pacing",
    "RfLedger",
    "Shape",
    "Stop",
    "Violation",
    "WorldCore",
    "WorldState",
    "apply_intervention",
    "body",
    "cc_radius",
    "check_command_target",
    "find_body",
    "find_obj",
    "identify_at",
    "initial_state",
    "locate",
    "obj",
    "object_geometry",
    "observe",
    "proximity",
    "replace_bodies",
    "replace_body",
    "replace_obj",
    "replace_objects",
    "run_lockstep",
    "safety_violations",
    "set_alive",
    "step",
    "with_object",
    "without_object",
]
