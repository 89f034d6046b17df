"""The brain's constants: the paper's first (Table 2, :see-if-stalled), then ours (timeouts, retries, costs)."""

from __future__ import annotations

__all__ = [
    "ANSWER_TTL",
    "BEHAVIOUR_RESERVE",
    "CLAIM_RESENDS",
    "CLAIM_RESEND_EVERY",
    "CLAIM_WAIT",
    "COST_COMMAND",
    "COST_ITEM",
    "COST_MARK",
    "COST_MESSAGE",
    "COST_NOTE",
    "COST_PING",
    "COST_PLAN_NODE",
    "COST_PLAN_TESTS",
    "COST_PRECONDITION",
    "COST_RF_BASE",
    "COST_RING",
    "COST_VISION",
    "DETOUR_DISTANCE",
    "DETOUR_TICKS",
    "HELP_CLEAR",
    "HELP_PATIENCE",
    "HELP_REFUSALS",
    "HOME_REACH",
    "HOP_LIMIT",
    "HOP_RETRIES",
    "HOP_TIMEOUT",
    "KEEP_SEEN",
    "LOCATE_RETRY_EVERY",
    "LOCATE_RETRY_MAX",
    "MAP_GUESS",
    "MAP_MAX",
    "MAP_MERGE",
    "MAP_OBJECT",
    "MAP_UNNAMED_TTL",
    "MAX_ANSWERS",
    "MAX_DEFERRED",
    "MAX_EPISODES",
    "MAX_MARKS",
    "MAX_RELAYS",
    "MAX_SEEN",
    "MAX_SEERS",
    "NAV_CORRIDOR",
    "NAV_GIVE_UP",
    "NAV_MARGIN",
    "NAV_REPLAN",
    "NAV_RETRY",
    "NAV_SIDES",
    "NOTE_EVERY",
    "NOTE_SILENCE",
    "OBSTACLE_MEMORY",
    "PROGRESS_EVERY",
    "PROGRESS_TIMEOUT",
    "RELAY_TTL",
    "RELOCATE_EVERY",
    "REQUEST_RESENDS",
    "RETRIEVE_SPEED",
    "RF_BYTES_PER_OP",
    "RIM_MARGIN",
    "SEND_RESERVE",
    "SENSE_TRIES",
    "STUCK_DISTANCE",
    "STUCK_TIME",
    "TOW_MARGIN",
    "USURP_TICKS",
    "WANDER_EVERY",
    "WATCH_MAX",
]

RETRIEVE_SPEED = 5.0  # Table 2's retrieve-speed: the paper's normal speed
STUCK_DISTANCE = 3.0  # "3 distance units" of progress expected ...
STUCK_TIME = 10  # ... over "ten clock ticks"
OBSTACLE_MEMORY = 12  # obstacle-memory is cleared after every 12 sensings
WANDER_EVERY = 25  # ticks between new wander target-directions

RELOCATE_EVERY = 10  # ticks between re-locates of a target that may be moving
LOCATE_RETRY_EVERY = 30  # ticks before the first re-locate after a definite failure; each further one doubles it
LOCATE_RETRY_MAX = 480  # the longest wait between re-locates of a target nobody sees (the plan never gives up)
USURP_TICKS = 20  # ticks a refused grasp keeps the grab row closed
HELP_REFUSALS = 1  # refused grasps after which a helper gives up: a held "obstacle" is someone's tow, it moves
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
HELP_CLEAR = 80  # a helper tows the obstacle at least this far from where it grasped it (two retrievers and an arm)
RIM_MARGIN = 25  # a helper's clear home keeps it and its tow this far (beyond its radius) inside the rim
HELP_PATIENCE = 300  # ticks a requester waits on one episode, heartbeats or not, before it steps aside
CLAIM_WAIT = 40  # ticks the requester waits for a claim before re-broadcasting
REQUEST_RESENDS = 3  # re-broadcasts of a HelpRequest before the requester steps aside (a detour)
MAX_EPISODES = 5  # help episodes in a row after which a stuck creature steps aside (a detour) before asking again
DETOUR_DISTANCE = 90  # how far beside its way a detour waypoint lies (about two retrievers and an obstacle)
DETOUR_TICKS = 60  # ticks a detour may take before the creature heads for its target again
NOTE_EVERY = 10  # ticks between the notes of a carried operator task (the handover protocol)
NOTE_SILENCE = 40  # ticks a task's notes may go unheard before an idle retriever takes it on (four missed)
WATCH_MAX = 16  # peers' tasks remembered at most
HOME_REACH = 40  # an adopted target this near its owner's home was delivered already (a body, an arm, an object)
TOW_MARGIN = 5  # a tow reading is run away from only this near contact (one normal-speed step): closer it jams

# Ops: a tick's work, charged as it is done (the budget is Budget.ops; the stages are in brain.py).
COST_PRECONDITION = 5  # evaluating one Table 2 precondition, or one protocol check a handler makes
COST_MESSAGE = 20  # decoding one RF message from the inbox and checking its address and id
COST_ITEM = 1  # one entry a handler walks or copies: a visited name, a relay, a kept reply, a roster name
COST_RF_BASE = 10  # composing one RF message: its envelope, its fields and the next seq
RF_BYTES_PER_OP = 8  # bytes of a frame encoded and handed to the radio per op, in the sending stage
COST_RING = 2  # reading the proximity ring once (its nearest return, if anything is in range)
COST_PING = 30  # processing one proximity reading (a ring return, or a bump felt without one)
COST_NOTE = 2  # rewriting one note of obstacle-memory when a new obstacle is recorded
COST_MARK = 1  # one distance-and-time record scanned by :see-if-stalled
COST_VISION = 50  # using one vision answer
COST_COMMAND = 20  # handling one operator command
BEHAVIOUR_RESERVE = 200  # ops kept back from inbox handling for the tick's own behaviour (at most a quarter)
SEND_RESERVE = 40  # ops kept back from upkeep and the plan for the sending stage (at most an eighth)

MAX_SEEN = 256  # message ids remembered for duplicate suppression
MAX_SEERS = 4  # creatures remembered to have vision, for the locate chain's order
KEEP_SEEN = 8  # the newest of them, kept until nothing else is left to trim from a memory over its budget
MAX_DEFERRED = 1024  # inbox messages carried over at most; beyond it the oldest are dropped and counted
MAX_MARKS = 32  # distance-and-time records kept

# The space map and map-guided navigation (navigation = "map", the paper's future work).
MAP_MAX = 40  # entries a map holds; past it the oldest unnamed returns go first (each one an event)
MAP_MERGE = 12  # a ring return this near an entry is that entry
MAP_GUESS = 12  # the radius an unnamed obstacle is given, its centre this far beyond the surface the ring hit
MAP_OBJECT = 20  # the radius of a named object whose size nobody said (a locate answer carries none)
MAP_UNNAMED_TTL = 150  # ticks an unnamed return is kept unrefreshed: it may have been a creature passing by
NAV_MARGIN = 4  # room kept between a planned path and an obstacle, beyond the creature's radius
NAV_REPLAN = 40  # ticks a path is followed before it is planned again on what the map knows then
NAV_GIVE_UP = 6  # plans for one goal, no waypoint reached between them, after which the reactive way is taken
NAV_RETRY = 5  # ticks at least between two plans for the same goal (a leg blocked by news waits this long)
NAV_SIDES = 8  # waypoints around each obstacle (the vertices of a polygon drawn round its grown disc)
NAV_CORRIDOR = 12  # obstacles a plan considers at most: those nearest the straight way
COST_PLAN_NODE = 2  # one waypoint the planner expands
COST_PLAN_TESTS = 32  # segment-against-obstacle tests per op
