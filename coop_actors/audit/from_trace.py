"""A fleet run's transcript, read back from its MCAP trace (the recorder hears every key of the run)."""

from __future__ import annotations

from pathlib import Path

import msgspec

from coop_actors.audit.transcript import Decision, Transcript
from coop_actors.trace.load import acts, fault_messages, frames, rf_messages, run_meta
from coop_actors.trace.reader import TraceReader
from protocol.errors import CoopError
from protocol.messages import Act, FaultItem, MsgId, Observation, Tick
from protocol.scenario import Scenario

__all__ = ["transcript_of"]

_obs = msgspec.json.Decoder(Observation)
_tick = msgspec.json.Decoder(Tick)


def transcript_of(path: str | Path, wall_clock: bool | None = None) -> Transcript:
    """Everything the checkers need of one recorded run (wall_clock: it was paced by one, ``--realtime``).

    Without wall_clock, the trace's own metadata says whether it was.
    """
    with TraceReader(str(path)) as reader:
        meta = run_meta(reader)
        if not meta.scenario_data:
            raise CoopError(f"trace {str(path)!r} names no scenario")
        sc = msgspec.convert(meta.scenario_data, Scenario)
        if meta.live_faults is not None:
            sc = msgspec.structs.replace(sc, faults=meta.faults)  # an operator changed them during the run
        tr = Transcript(sc, meta.seed, wall_clock=meta.realtime_hz > 0 if wall_clock is None else wall_clock)
        restarted: list[tuple[str, int]] = []  # (creature, tick): the new incarnation is read off its acts below
        for _, f in frames(reader):
            tr.frames[f.tick] = f
            restarted.extend((ev.creature, ev.tick) for ev in f.events if ev.kind == "restarted")
        newest: dict[tuple[int, str], Act] = {}
        for _, a in acts(reader, Act):
            key = (a.tick, a.sender)
            if key not in newest or a.inc > newest[key].inc:  # an old incarnation's act is never applied
                newest[key] = a
        for a in newest.values():
            tr.add_act(a)
        seen: set[MsgId] = set()
        for _, m in rf_messages(reader):
            mid = MsgId(m.sender, m.inc, m.seq)
            if mid not in seen:  # the bus may repeat a message; it was sent once
                seen.add(mid)
                tr.rf.append(m)
        tr.rf.sort(key=lambda m: (m.tick, m.sender, m.inc, m.seq))
        for _topic, _t, data in reader.messages(["/world/tick"]):
            try:
                tick = _tick.decode(data)
            except msgspec.DecodeError:
                continue
            tr.rosters.setdefault(tick.tick, list(tick.roster))
        for _, batch in fault_messages(reader):
            for (sender, inc, seq), kind, sent, due, cause in batch.items:
                item = FaultItem(MsgId(sender, inc, seq), kind, sent, list(due), cause)
                tr.decisions.append(Decision(batch.receiver, batch.inc, item))
        for _topic, _t, data in reader.messages(["/world/obs"]):
            try:
                o = _obs.decode(data)
            except msgspec.DecodeError:
                continue
            if o.to is not None:
                tr.obs[(o.to, o.tick)] = o
    _name_incarnations(tr, restarted)
    return tr


def _name_incarnations(tr: Transcript, restarted: list[tuple[str, int]]) -> None:
    """A restart event names the creature; its first act from that tick on tells the new incarnation."""
    for name, tick in sorted(restarted, key=lambda r: r[1]):
        incs = [a.inc for t in sorted(tr.acts) if t >= tick for n, a in tr.acts[t].items() if n == name]
        if incs:
            tr.restarts[(name, incs[0])] = tick
