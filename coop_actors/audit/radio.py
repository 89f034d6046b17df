"""Checkers of the RF protocols, from the messages as sent and the deliveries: help, locate, duplicates, incarnations.

Each returns every violation it finds, with the tick, the creatures and the message ids involved.
"""

from __future__ import annotations

import itertools
from collections import defaultdict

from coop_actors.audit.transcript import Transcript, msg_id
from protocol.messages import HelpClaim, HelpConfirm, HelpDone, HelpProgress, LocateReply, LocateRequest, MsgId
from protocol.summary import Finding

__all__ = ["check_duplicates", "check_help", "check_incarnations", "check_locate"]


def check_help(tr: Transcript) -> list[Finding]:
    """help: at most one creature acts as helper for one help episode, and it is the one its requester confirmed."""
    out: list[Finding] = []
    confirmed: dict[tuple[str, int, int], HelpConfirm] = {}  # (requester, inc, episode) -> first confirm
    latest: dict[tuple[str, int], HelpConfirm] = {}  # (requester, episode) -> latest confirm of any incarnation
    for m in tr.rf:
        if isinstance(m, HelpConfirm):
            key = (m.sender, m.inc, m.episode)
            first = confirmed.setdefault(key, m)
            if first.helper != m.helper:
                out.append(
                    Finding(
                        "help",
                        m.tick,
                        f"{m.sender} confirmed two helpers for episode {m.episode}: {first.helper} and {m.helper}",
                        [m.sender, first.helper, m.helper],
                        [msg_id(first), msg_id(m)],
                    )
                )
            latest[(m.sender, m.episode)] = m
        elif isinstance(m, HelpProgress | HelpDone) and (not isinstance(m, HelpDone) or m.success):
            conf = latest.get((m.to, m.episode))
            if conf is None or conf.helper != m.sender:
                who = "nobody" if conf is None else conf.helper
                ids = [msg_id(m)] + ([msg_id(conf)] if conf is not None else [])
                out.append(
                    Finding(
                        "help",
                        m.tick,
                        f"{m.sender} acts as helper of {m.to}'s episode {m.episode}, but {m.to} confirmed {who}",
                        [m.sender, m.to],
                        ids,
                    )
                )
    return out


def check_locate(tr: Transcript, hop_timeout: int) -> list[Finding]:
    """locate: a thread visits each creature at most once, keeps one forward outstanding, answers along itself."""
    out: list[Finding] = []
    by_id = tr.by_id()
    delivered = tr.deliveries()
    chain: dict[MsgId, list[str]] = {}  # request id -> creatures of its thread up to and including its addressee
    relay: dict[MsgId, tuple[str, MsgId]] = {}  # request id -> the (sender, first id) of the relay that sent it
    sends: dict[tuple[str, MsgId], list[LocateRequest]] = defaultdict(list)
    replies: dict[tuple[str, MsgId], list[LocateReply]] = defaultdict(list)
    for m in tr.rf:
        if isinstance(m, LocateRequest):
            mid = msg_id(m)
            own = m.cause is not None and m.cause.sender == m.sender and m.cause in chain
            if m.cause is None or (m.cause not in chain):
                before, key = [m.sender], (m.sender, m.cause or mid)
            elif own:
                # A retry of a hop, or the next hop after one timed out: the same relay, the same thread.
                before, key = chain[m.cause][:-1], relay[m.cause]
            else:
                before, key = chain[m.cause], (m.sender, m.cause)
            if m.to in before:
                out.append(
                    Finding(
                        "locate",
                        m.tick,
                        f"{m.sender} passed a locate request back to {m.to}, already on its thread {'>'.join(before)}",
                        [*before, m.to],
                        [mid] + ([m.cause] if m.cause else []),
                    )
                )
            chain[mid], relay[mid] = [*before, m.to], key
            sends[key].append(m)
        elif isinstance(m, LocateReply):
            replies[(m.sender, m.cause)].append(m)
            asked = by_id.get(m.cause)
            if isinstance(asked, LocateRequest) and m.to != asked.sender:
                out.append(
                    Finding(
                        "locate",
                        m.tick,
                        f"{m.sender} answered {asked.sender}'s request to {m.to}, off the thread",
                        [m.sender, asked.sender, m.to],
                        [msg_id(m), m.cause],
                    )
                )
    for (sender, _first), asks in sends.items():
        for prev, nxt in itertools.pairwise(asks):
            answered = any(
                t <= nxt.tick
                for r in replies.get((prev.to, msg_id(prev)), [])
                for t in delivered.get((sender, msg_id(r)), [])
            )
            gone = not _alive(tr, prev.to, nxt.tick)  # killed at nxt.tick: off that tick's roster already
            if not answered and not gone and nxt.tick - prev.tick < hop_timeout:
                out.append(
                    Finding(
                        "locate",
                        nxt.tick,
                        f"{sender} had two requests of one thread outstanding: to {prev.to} at tick {prev.tick}"
                        f" and to {nxt.to} at tick {nxt.tick}, with no answer or hop timeout between",
                        [sender, prev.to, nxt.to],
                        [msg_id(prev), msg_id(nxt)],
                    )
                )
    for (sender, cause), rs in replies.items():
        if len(rs) > 1 and len(delivered.get((sender, cause), [])) <= 1:  # twice after two copies: duplicates
            out.append(
                Finding(
                    "locate",
                    rs[1].tick,
                    f"{sender} answered one locate request {len(rs)} times",
                    [sender],
                    [cause, *(msg_id(r) for r in rs)],
                )
            )
    return out


def _alive(tr: Transcript, name: str, t: int) -> bool:
    """Whether name was on tick t's roster (killed, crashed or not yet back: off it), as its creatures saw it."""
    roster = tr.rosters.get(t)
    if roster is not None:
        return name in roster
    f = tr.frames.get(t)
    return f is None or any(b.name == name and b.alive for b in f.bodies)


_Effect = tuple[str, int, str]  # (the creature that acted, its incarnation, what it did)


def check_duplicates(tr: Transcript) -> list[Finding]:
    """duplicates: a message handed over in several copies is acted on once (one answer, forward, confirm or help).

    Acting on a message leaves effects in the transcript, each counted against the distinct messages
    behind it: a locate request gets one reply and one forward to each next hop from its addressee; an
    episode's confirms are at most the distinct claims its requester was handed; a helper starts one help
    per distinct confirm naming it. More effects than that, with one of those messages handed over twice,
    is a finding. Re-sends (claims, confirms, dones, locate retries) have ids of their own: never copies.
    """
    out: list[Finding] = []
    copies = tr.deliveries()
    behind: dict[_Effect, set[MsgId]] = defaultdict(set)
    effects: dict[_Effect, list[tuple[int, MsgId | None]]] = defaultdict(list)  # (tick, the message, if one)
    for m in tr.rf:
        if isinstance(m, HelpConfirm):
            effects[(m.sender, m.inc, f"confirm of episode {m.episode}")].append((m.tick, msg_id(m)))
            continue
        if isinstance(m, LocateReply):
            cause, key = m.cause, (m.sender, m.inc, f"reply to {m.cause}")
        elif isinstance(m, LocateRequest) and m.cause is not None and m.cause.sender != m.sender:
            cause, key = m.cause, (m.sender, m.inc, f"forward of {m.cause} to {m.to}")  # a retry names its own ask
        else:
            continue
        behind[key].add(cause)
        effects[key].append((m.tick, msg_id(m)))
    by_id = tr.by_id()
    for act in tr.all_acts():
        for mid in act.delivered:
            got = by_id.get(mid)
            if isinstance(got, HelpClaim) and got.to == act.sender:
                behind[(act.sender, act.inc, f"confirm of episode {got.episode}")].add(mid)
            elif isinstance(got, HelpConfirm) and got.helper == act.sender:
                behind[(act.sender, act.inc, f"help of {got.sender}")].add(mid)
        for ev in act.events:
            if ev.kind == "help_claimed":
                effects[(act.sender, act.inc, f"help of {ev.other}")].append((act.tick, None))
    for key, done in effects.items():
        who, _inc, what = key
        ids = behind.get(key, set())
        twice = sorted((mid for mid in ids if len(copies.get((who, mid), [])) > 1), key=str)
        if len(done) <= len(ids) or not twice:
            continue
        n = max(len(copies[(who, mid)]) for mid in twice)
        out.append(
            Finding(
                "duplicates",
                done[len(ids)][0],
                f"{who} was handed {twice[0]} {n} times and acted on it again: {len(done)} x {what}"
                f" from {len(ids)} message(s)",
                [who],
                [*twice, *(mid for _, mid in done if mid is not None)],
            )
        )
    return out


def check_incarnations(tr: Transcript) -> list[Finding]:
    """incarnations: nothing from a dead incarnation is acted on after its restart."""
    out: list[Finding] = []
    if not tr.restarts:
        return out
    episodes: dict[tuple[str, int], int] = {}  # (requester, episode) -> incarnation that confirmed it last
    for m in tr.rf:
        if isinstance(m, HelpConfirm):
            episodes[(m.sender, m.episode)] = m.inc
        cause = getattr(m, "cause", None)
        if cause is not None:
            at = tr.restarts.get((cause.sender, cause.inc + 1))
            if at is not None and m.tick >= at:
                out.append(
                    Finding(
                        "incarnations",
                        m.tick,
                        f"{m.sender} answered {cause} of {cause.sender}'s incarnation {cause.inc}"
                        f" after it restarted as {cause.inc + 1} at tick {at}",
                        [m.sender, cause.sender],
                        [msg_id(m), cause],
                    )
                )
        if isinstance(m, HelpProgress | HelpDone):
            was = episodes.get((m.to, m.episode))
            at = tr.restarts.get((m.to, was + 1)) if was is not None else None
            if at is not None and m.tick >= at:
                out.append(
                    Finding(
                        "incarnations",
                        m.tick,
                        f"{m.sender} still helps {m.to}'s incarnation {was} (episode {m.episode})"
                        f" after it restarted at tick {at}",
                        [m.sender, m.to],
                        [msg_id(m)],
                    )
                )
    return out
