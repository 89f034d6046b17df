"""The audit's own limits, from the paper and the fault model: never the brain's, whose drift they must catch."""

from __future__ import annotations

from protocol.faults import REORDER_HOLD

__all__ = ["HOP_TIMEOUT", "RETRIEVE_SPEED"]

# Table 2's retrieve-speed, for which the paper gives no value of its own: its "normal speed = 5", one step,
# so a task is done only within a normal step of where it ends.
RETRIEVE_SPEED = 5.0

# Under fair faults a locate hop's request and reply each arrive a tick after they go, held back at most
# REORDER_HOLD ticks more, and a beacon answers a tick after it looks: 2 * (1 + 4) + 1 = 11 ticks. A relay
# that asks again sooner has two forwards of one thread outstanding while the first may still be answered.
HOP_TIMEOUT = 2 * (1 + REORDER_HOLD) + 1
