"""The brain's constants: the paper's first (Table 2, :see-if-stalled), then ours (timeouts, retries, costs)."""

from __future__ import annotations

__all__ = [
    "ANSWER_TTL",
    "BEHAVIOUR_RESERVE",
    "CLAIM_RESENDS",
    "CLAIM_RESEND_EVERY",
    "CLAIM_WAIT",
    "COST_COMMAND",
    "COST_MESSAGE",
    "COST_PING",
    "COST_PRECONDITION",
    "COST_RF_BASE",
    "COST_VISION",
    "HELP_REFUSALS",
    "HOP_LIMIT",
    "HOP_RETRIES",
    "HOP_TIMEOUT",
    "LOCATE_ATTEMPTS",
    "LOCATE_RETRY_EVERY",
    "MAX_ANSWERS",
    "MAX_DEFERRED",
    "MAX_EPISODES",
    "MAX_MARKS",
    "MAX_RELAYS",
    "MAX_SEEN",
    "OBSTACLE_MEMORY",
    "PROGRESS_EVERY",
    "PROGRESS_TIMEOUT",
    "RELAY_TTL",
    "RELOCATE_EVERY",
    "REQUEST_RESENDS",
    "RETRIEVE_SPEED",
    "SENSE_TRIES",
    "STUCK_DISTANCE",
    "STUCK_TIME",
    "USURP_TICKS",
    "WANDER_EVERY",
]

RETRIEVE_SPEED = 5.0  # Table 2's retrieve-speed: the paper's normal speed
STUCK_DISTANCE = 3.0  # "3 distance units" of progress expected ...
STUCK_TIME = 10  # ... over "ten clock ticks"
OBSTACLE_MEMORY = 12  # obstacle-memory is cleared after every 12 sensings
WANDER_EVERY = 25  # ticks between new wander target-directions

RELOCATE_EVERY = 40  # ticks between re-locates of a target that may be moving
LOCATE_RETRY_EVERY = 30  # ticks between locate attempts after a definite failure
LOCATE_ATTEMPTS = 4  # definite failures in a row before a task fails
USURP_TICKS = 20  # ticks a refused grasp keeps the grab row closed
HELP_REFUSALS = 3  # refused grasps after which a helper gives up (the "obstacle" may be the requester's own tow)
HOP_TIMEOUT = 12  # ticks to wait for one hop of the locate chain to answer
HOP_RETRIES = 2  # re-sends of the same hop before it counts as visited
HOP_LIMIT = 12  # longest locate chain
SENSE_TRIES = 3  # vision attempts (e.g. while "moving") before a beacon relays instead
MAX_RELAYS = 16  # locate requests one creature carries at once
MAX_ANSWERS = 16  # recent replies kept to repair a lost one
ANSWER_TTL = 60  # ticks a reply is kept for repair
RELAY_TTL = 600  # ticks after which a relay is abandoned whatever happened

CLAIM_RESEND_EVERY = 8  # ticks between re-sends of an unconfirmed HelpClaim
CLAIM_RESENDS = 3  # re-sends of a HelpClaim before the claimer forgets it
PROGRESS_EVERY = 10  # ticks between a helper's heartbeats
PROGRESS_TIMEOUT = 60  # ticks of helper silence before the requester gives up on it
CLAIM_WAIT = 40  # ticks the requester waits for a claim before re-broadcasting
REQUEST_RESENDS = 3  # re-broadcasts of a HelpRequest before the task fails
MAX_EPISODES = 5  # help episodes per task before "stuck_without_help"

COST_PRECONDITION = 5
COST_MESSAGE = 20
COST_RF_BASE = 10
COST_PING = 30
COST_VISION = 50
COST_COMMAND = 20
BEHAVIOUR_RESERVE = 200  # ops kept back from inbox handling for the tick's own behaviour

MAX_SEEN = 256  # message ids remembered for duplicate suppression
MAX_DEFERRED = 1024  # inbox messages carried over at most
MAX_MARKS = 32  # distance-and-time records kept
