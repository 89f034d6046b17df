"""The world: geometry, physics and sensing as pure functions, and the service shell around them.

The pure core is exported here; the process shell is `world_service.service` (it needs Zenoh).
"""

from world_service.checkers import RfLedger, Violation, safety_violations
from world_service.geometry import cc_radius, object_geometry
from world_service.interventions import InterventionError, apply_intervention, check_command_target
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
    "Obj",
    "RfLedger",
    "Shape",
    "Violation",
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
    "safety_violations",
    "set_alive",
    "step",
    "with_object",
    "without_object",
]
