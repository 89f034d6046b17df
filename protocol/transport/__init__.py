"""The RF bus: the one place that touches Zenoh, shared by the world service and the creatures.

Why here: ``protocol`` says what travels and under which key; this subpackage says how it
travels. Both services depend on ``protocol`` already, so putting the carrier beside the
messages lets ``world_service`` and ``coop_actors`` share it without importing each other.
The rest of ``protocol`` stays pure (no I/O, no Zenoh); a test holds it to that.
"""

from protocol.transport.bus import Bus
from protocol.transport.clock import Clock, MonotonicClock, Waker
from protocol.transport.config import LEASE_MS, READY, client_config, free_port, router_config
from protocol.transport.handoff import HANDOFF_LIMIT, Handoff, Inbox, RejectCounter
from protocol.transport.phases import PHASES_ENV, PhaseMarks, tick_breakdown

__all__ = [
    "HANDOFF_LIMIT",
    "LEASE_MS",
    "PHASES_ENV",
    "READY",
    "Bus",
    "Clock",
    "Handoff",
    "Inbox",
    "MonotonicClock",
    "PhaseMarks",
    "RejectCounter",
    "Waker",
    "client_config",
    "free_port",
    "router_config",
    "tick_breakdown",
]
