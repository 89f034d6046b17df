"""Pure creature brains (no clock, no I/O, no global randomness): Table 2, avoidance, the locate chain, help, maps."""

from coop_actors.behaviours.brain import decide
from coop_actors.behaviours.context import Output
from coop_actors.behaviours.memory import (
    Answer,
    Claim,
    Entry,
    Mark,
    Memory,
    Nav,
    Note,
    Relay,
    Rescue,
    Task,
    initial_memory,
    trim_memory,
)
from coop_actors.behaviours.persona import Persona, persona_from_spec

__all__ = [
    "Answer",
    "Claim",
    "Entry",
    "Mark",
    "Memory",
    "Nav",
    "Note",
    "Output",
    "Persona",
    "Relay",
    "Rescue",
    "Task",
    "decide",
    "initial_memory",
    "persona_from_spec",
    "trim_memory",
]
