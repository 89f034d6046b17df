"""What a creature is, fixed for a run: its persona, built from its scenario entry."""

from __future__ import annotations

from msgspec import Struct

from protocol.messages import CreatureKind
from protocol.scenario import CHIRP_EVERY, CreatureSpec, Navigation

__all__ = ["Persona", "persona_from_spec"]


class Persona(Struct, frozen=True):
    """What a creature is: fixed for a run, from the scenario."""

    run: str
    name: str
    kind: CreatureKind
    inc: int
    seed: int
    radius: float
    speed: float = 5.0
    caution_speed: float = 1.0
    range_factor: float = 2.0
    arm_length: float = 8.0
    has_vision: bool = False
    chirp_every: int = CHIRP_EVERY  # a wanderer's ticks between chirps; 0: never
    area: float = 0.0  # the work area's radius, known from the scenario; 0: not known
    navigation: Navigation = "reactive"


def persona_from_spec(
    spec: CreatureSpec, run: str, inc: int, seed: int, area: float = 0.0, navigation: Navigation = "reactive"
) -> Persona:
    """Build a creature's persona from its scenario entry (navigation: the scenario's, unless the entry has one)."""
    return Persona(
        run=run,
        name=spec.name,
        kind=spec.kind,
        inc=inc,
        seed=seed,
        radius=spec.radius,
        speed=spec.speed,
        caution_speed=spec.caution_speed,
        range_factor=spec.range_factor,
        arm_length=spec.arm_length,
        has_vision=spec.vision_range > 0,
        chirp_every=spec.chirp_every,
        area=area,
        navigation=spec.navigation or navigation,
    )
