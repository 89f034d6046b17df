"""Poses and radio links: the small shapes that ticks, frames and the radio share (below them all in imports)."""

from __future__ import annotations

from msgspec import Struct

from protocol.wire import Degrees, Int16, Name, UInt16

__all__ = ["BodyPose", "Link", "ObjectPose"]


class Link(Struct, frozen=True, array_like=True):
    """One sender a receiver can hear at a tick, and the probability the medium loses its message."""

    sender: Name
    loss: float


class BodyPose(Struct, frozen=True, array_like=True):
    """A creature's pose in a world frame."""

    name: Name
    x: Int16
    y: Int16
    heading: Degrees
    radius: UInt16
    arm_extended: bool
    arm_direction: Degrees
    holding: Name | None
    alive: bool


class ObjectPose(Struct, frozen=True, array_like=True):
    """An object's pose in a world frame."""

    name: Name
    shape: str
    size: UInt16
    x: Int16
    y: Int16
    heading: Degrees
    held_by: Name | None
