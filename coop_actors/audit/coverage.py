"""What a run walked (pure): FoundationDB-style probes counted from its transcript, so a campaign says what it tested.

Counted: each Table 2 row a retriever ran (the act's plan), each step of the help protocol and of the locate
chain, restarts, kills, late acts, handovers, tow contacts, grasps refused or failed, and each robot-fault kind.
"""

from __future__ import annotations

from collections import Counter

from coop_actors.audit.transcript import Transcript
from protocol.messages import HelpCancel, HelpClaim, HelpConfirm, HelpDone, HelpRequest, LocateReply, LocateRequest

__all__ = ["PROBES", "coverage"]

# Table 2's rows as the brain names its plan (coop_actors.behaviours.retrieval), and what is done between them.
TABLE2 = {
    "move-home": "row1 move-home",
    "turning-for-home": "row2 turn-for-home",
    "heading-home": "row2 turn-for-home",
    "grab-object": "row3 grab-object",
    "still-trying": "row4 still-trying",
    "move-out": "row5 move-out",
    "idle": "row6 idle",
}

PROBES: tuple[str, ...] = (
    *sorted(set(TABLE2.values())),
    "help request",
    "help claim",
    "help confirm",
    "help refuse",
    "help withdraw",
    "help done",
    "help timeout",
    "locate forward",
    "locate relay",
    "locate answer",
    "locate timeout",
    "locate retry",
    "restart",
    "kill",
    "late act",
    "handover",
    "handover yield",
    "tow contact",
    "grasp refused",
    "runaway",
    "stuck",
)


# The world's events that walk a probe, one each.
EVENT_PROBES = {
    "restarted": "restart",
    "killed": "kill",
    "died": "kill",
    "late_act": "late act",
    "task_adopted": "handover",
    "task_yielded": "handover yield",
    "grasp_refused": "grasp refused",
    "help_timeout": "help timeout",
    "locate_failed": "locate timeout",
    "stuck": "stuck",
}


def coverage(tr: Transcript) -> dict[str, int]:
    """Per probe, how many times this run walked it (probes never walked are 0; robot faults as ``robot <kind>``)."""
    c: Counter[str] = Counter({p: 0 for p in PROBES})
    helpers = {(m.sender, m.episode): m.helper for m in tr.rf if isinstance(m, HelpConfirm)}
    for act in tr.all_acts():
        row = TABLE2.get(act.plan)
        if row is not None:
            c[row] += 1
        if act.plan == "runaway":
            c["runaway"] += 1
    for m in tr.rf:
        if isinstance(m, HelpRequest):
            c["help request"] += 1
        elif isinstance(m, HelpClaim):
            c["help claim"] += 1
            if helpers.get((m.to, m.episode), m.sender) != m.sender:
                c["help refuse"] += 1  # another claimer was confirmed: this one is turned away
        elif isinstance(m, HelpConfirm):
            c["help confirm"] += 1
        elif isinstance(m, HelpCancel):
            c["help withdraw"] += 1
        elif isinstance(m, HelpDone):
            c["help done"] += 1
        elif isinstance(m, LocateRequest):
            if m.cause is None:
                c["locate forward"] += 1
            elif m.cause.sender == m.sender:
                c["locate retry"] += 1
            else:
                c["locate relay"] += 1
        elif isinstance(m, LocateReply):
            c["locate answer"] += 1
    for f in tr.frames.values():
        for ev in f.events:
            if ev.kind == "robot_fault":
                c[f"robot {ev.reason}"] += 1
            elif ev.kind in EVENT_PROBES:
                c[EVENT_PROBES[ev.kind]] += 1
    c["tow contact"] += sum(1 for o in tr.obs.values() if o.tow_proximity is not None)
    return dict(sorted(c.items()))
