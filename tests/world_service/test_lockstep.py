"""The world's tick loop on a fake clock: barrier, deadline, resend, process faults and pacing, without sleeping."""

from __future__ import annotations

import asyncio
import heapq
import itertools
from collections.abc import Callable, Mapping
from typing import Any, Literal

import msgspec

from coop_actors.behaviours import persona_from_spec
from coop_actors.loop import CreatureLoop
from protocol.codec import encode, rf_codec
from protocol.messages import Continue, Hello, Observation, Pause, Retrieve, RfMsg, Tick, WorldFrame
from protocol.scenario import OperatorLink, Scenario, parse_scenario
from protocol.summary import Timing
from protocol.transport.clock import Waker
from world_service.driver import RESEND_S, Pacing, Stop, run_lockstep
from world_service.lockstep import WorldCore
from world_service.sensing import observe

RUN = "lockstep-test"
DEADLINE_S = 5.0


class FakeClock:
    """A clock whose waits jump straight to the next timer or the timeout, whichever is first (trio's autojump)."""

    def __init__(self) -> None:
        self.t = 0.0
        self._timers: list[tuple[float, int, Callable[[], object]]] = []
        self._order = itertools.count()
        self.waited: list[float] = []

    def now(self) -> float:
        return self.t

    def call_at(self, when: float, fn: Callable[[], object]) -> None:
        heapq.heappush(self._timers, (when, next(self._order), fn))

    async def wait(self, waker: Waker, timeout: float) -> None:
        await asyncio.sleep(0)  # a wait yields to the loop, as a real one does: what the bus handed over runs
        self.waited.append(timeout)
        end = self.t + timeout
        if self._timers and self._timers[0][0] <= end:
            when, _, fn = heapq.heappop(self._timers)
            self.t = max(self.t, when)
            fn()
            return
        self.t = end


def scenario(n: int = 2, max_ticks: int = 5, **faults: Any) -> Scenario:
    creatures = [{"name": f"w{i}", "kind": "wanderer", "x": -100 + 60 * i, "y": 0} for i in range(1, n + 1)]
    return parse_scenario(
        {"name": "t", "radius": 300, "max_ticks": max_ticks, "creatures": creatures, "faults": faults}
    )


class Port:
    """Runs each creature loop a tick names, like the in-process engine; some acts can be held back."""

    def __init__(self, core: WorldCore, clock: FakeClock, seed: int = 1) -> None:
        self.core = core
        self.clock = clock
        sc = core.sc
        self.loops = {
            c.name: CreatureLoop(persona_from_spec(c, RUN, 1, seed, sc.radius), c.budget, sc.faults, seed)
            for c in sc.creatures
        }
        self.silent: set[str] = set()  # never answer
        self.lose_first: set[str] = set()  # the first copy of each observation is lost on the way to them
        self.publishes: list[tuple[int, list[str], float]] = []  # (tick, whose observations went with it, when)
        self.ticks: list[Tick] = []
        self.procs: list[tuple[str, str, int]] = []
        self.frames: list[WorldFrame] = []
        self.hello_after_s: float | None = 0.5  # a restarted creature says hello this long after its restart
        self.act_order: Callable[[list[str]], list[str]] = lambda names: names
        self.acts_by_callback = False  # acts reach the world as a bus hands them over: once its loop yields
        self.tick_costs_s = 0.0  # the clock moves on this much while the creatures work on a tick

    def publish_tick(self, tick: Tick, obs: Mapping[str, Observation]) -> None:
        targets = sorted(obs)
        self.publishes.append((tick.tick, targets, self.clock.now()))
        self.ticks.append(tick)
        heard: list[RfMsg] = []
        for name in self.act_order(targets):
            if name in self.silent:
                continue
            if name in self.lose_first and sum(1 for t, ns, _ in self.publishes if t == tick.tick and name in ns) == 1:
                continue
            out = self.loops[name].step(tick, obs[name], 0)
            heard.extend(rf_codec.decode(data, RUN) for _, data in out.rf)
            if self.acts_by_callback:
                asyncio.get_running_loop().call_soon(self.core.on_act, out.act)
            else:
                self.core.on_act(out.act)
        self.clock.t += self.tick_costs_s
        for msg in heard:
            for loop in self.loops.values():
                loop.receive(msg)

    def publish_frame(self, frame: WorldFrame) -> None:
        self.frames.append(frame)

    async def proc(self, action: Literal["kill", "restart"], creature: str, inc: int) -> None:
        self.procs.append((action, creature, inc))
        if action == "restart" and self.hello_after_s is not None:
            c = self.core.sc.creature(creature)
            self.loops[creature] = CreatureLoop(
                persona_from_spec(c, RUN, inc, 1, self.core.sc.radius), c.budget, self.core.sc.faults, 1
            )
            hello = Hello(run=RUN, sender=creature, inc=inc, seq=0, tick=0, kind=c.kind, pid=0)
            self.clock.call_at(self.clock.now() + self.hello_after_s, lambda: self.core.on_hello(hello))

    def expect_acts(self, remaining: Callable[[], int]) -> int:
        return remaining()

    def acts_settled(self) -> None:
        pass


def start(sc: Scenario, realtime_hz: float = 0.0) -> tuple[WorldCore, Port, FakeClock, Pacing]:
    core = WorldCore(sc, 1, RUN)
    clock = FakeClock()
    for c in sc.creatures:
        core.on_hello(Hello(run=RUN, sender=c.name, inc=1, seq=0, tick=0, kind=c.kind, pid=0))
    return core, Port(core, clock), clock, Pacing(DEADLINE_S, 30.0, realtime_hz)


async def test_a_tick_whose_creatures_all_act_at_once_waits_for_nothing() -> None:
    core, port, clock, pacing = start(scenario())
    outcome, _ = await run_lockstep(core, port, clock, pacing, Stop())
    assert outcome == "max_ticks"
    assert core.state.tick == 5
    assert clock.waited == [] and clock.now() == 0.0
    assert [t for t, _, _ in port.publishes] == [1, 2, 3, 4, 5]
    assert [f.tick for f in port.frames] == [1, 2, 3, 4, 5]


async def test_a_silent_creature_costs_the_deadline_each_tick_and_is_counted_as_missing_it() -> None:
    core, port, clock, pacing = start(scenario(max_ticks=3))
    port.silent = {"w2"}
    await run_lockstep(core, port, clock, pacing, Stop())
    assert core.members["w2"].missed == 3
    assert core.members["w1"].missed == 0
    assert clock.now() == DEADLINE_S * 3
    # Within each tick the silent creature, and only it, is sent its observation again every RESEND_S.
    first = [at for t, names, at in port.publishes if t == 1]
    assert [names for t, names, _ in port.publishes if t == 1][1:] == [["w2"]] * (len(first) - 1)
    gaps = [b - a for a, b in itertools.pairwise(first)]
    assert all(abs(g - RESEND_S) < 1e-9 for g in gaps[:-1]) and 0 < gaps[-1] <= RESEND_S + 1e-9
    assert len(first) >= DEADLINE_S / RESEND_S


async def test_a_creature_that_lost_its_tick_gets_it_again_after_the_resend_interval_and_misses_nothing() -> None:
    core, port, clock, pacing = start(scenario(max_ticks=2))
    port.lose_first = {"w1"}
    await run_lockstep(core, port, clock, pacing, Stop())
    assert core.members["w1"].missed == 0
    assert [(t, names) for t, names, _ in port.publishes] == [
        (1, ["w1", "w2"]),
        (1, ["w1"]),
        (2, ["w1", "w2"]),
        (2, ["w1"]),
    ]
    assert [at for _, _, at in port.publishes] == [0.0, RESEND_S, RESEND_S, 2 * RESEND_S]


async def test_a_scheduled_kill_and_restart_go_through_the_port_and_wait_for_the_new_incarnation() -> None:
    sc = scenario(max_ticks=6, kills=[{"creature": "w2", "tick": 2, "restart": 4}])
    core, port, clock, pacing = start(sc)
    await run_lockstep(core, port, clock, pacing, Stop())
    assert port.procs == [("kill", "w2", 0), ("restart", "w2", 2)]
    assert [(e.tick, e.kind, e.creature) for e in core.events if e.kind in ("killed", "restarted")] == [
        (2, "killed", "w2"),
        (4, "restarted", "w2"),
    ]
    assert core.members["w2"].inc == 2 and core.members["w2"].missed == 0
    assert clock.now() == 0.5  # the restart waited exactly until the new incarnation's hello
    ticks_without_w2 = [t for t, names, _ in port.publishes if "w2" not in names]
    assert ticks_without_w2 == [2, 3]


async def test_a_restart_whose_creature_never_says_hello_gives_up_after_the_startup_timeout() -> None:
    sc = scenario(max_ticks=4, kills=[{"creature": "w2", "tick": 1, "restart": 2}])
    core, port, clock, pacing = start(sc)
    port.hello_after_s = None
    await run_lockstep(core, port, clock, pacing, Stop())
    assert clock.now() == pacing.startup_timeout_s
    assert "w2" not in core.roster()


async def test_realtime_ticks_follow_a_fixed_schedule_whatever_the_step_costs() -> None:
    core, port, clock, pacing = start(scenario(max_ticks=4), realtime_hz=10.0)
    await run_lockstep(core, port, clock, pacing, Stop())
    assert [round(at, 6) for _, _, at in port.publishes] == [0.0, 0.1, 0.2, 0.3]


async def test_a_wall_clock_world_behind_its_schedule_still_takes_every_act_that_came() -> None:
    # Each tick costs ten periods, so the world never has to wait for its schedule; it must still let the acts in.
    core, port, clock, pacing = start(scenario(max_ticks=6), realtime_hz=1000.0)
    port.acts_by_callback, port.tick_costs_s = True, 0.01
    await run_lockstep(core, port, clock, pacing, Stop())
    assert [sorted(f.acted) for f in port.frames] == [["w1", "w2"]] * 6
    assert core.late_acts == 0


async def test_a_stop_during_the_barrier_ends_the_run_as_interrupted_at_once() -> None:
    core, port, clock, pacing = start(scenario(max_ticks=100))
    port.silent = {"w1"}
    stop = Stop()
    clock.call_at(1.0, stop.set)
    outcome, _ = await run_lockstep(core, port, clock, pacing, stop)
    assert outcome == "interrupted"
    assert core.state.tick == 1
    assert clock.now() == 1.0


async def test_the_order_in_which_acts_arrive_changes_nothing() -> None:
    digests = []
    for order in (lambda ns: ns, lambda ns: list(reversed(ns))):
        core, port, clock, pacing = start(scenario(n=4, max_ticks=40, loss=0.2, dup=0.1, latency=[1, 3]))
        port.act_order = order
        await run_lockstep(core, port, clock, pacing, Stop())
        digests.append((core.digest.hexdigest(), msgspec.json.encode(core.events)))
    assert digests[0] == digests[1]


TICK_FIELDS = {"type", "run", "sender", "inc", "seq", "tick", "sent", "roster"}


def test_the_tick_every_creature_hears_carries_no_observation_and_each_target_gets_its_own() -> None:
    core, _port, _clock, _pacing = start(scenario(n=3))
    t = core.open_tick()
    cmd = Retrieve(run=RUN, sender="operator", inc=0, seq=0, tick=t, creature="w2", object="x")
    tick, obs = core.tick_message(t, {"w2": [cmd]}, core.roster())
    assert set(msgspec.msgpack.decode(encode(tick))) <= TICK_FIELDS
    assert not any(isinstance(v, Observation) for v in msgspec.structs.asdict(tick).values())
    assert tick.roster == ["w1", "w2", "w3"] and tick.tick == t
    assert sorted(obs) == ["w1", "w2", "w3"]
    for name, o in obs.items():
        own = observe(core.state, name, run=RUN, tick=t, commands=[cmd] if name == "w2" else [])
        assert o == msgspec.structs.replace(own, to=name)
    assert [len(o.commands) for _, o in sorted(obs.items())] == [0, 1, 0]  # a command reaches its creature alone
    assert len({(o.x, o.y) for o in obs.values()}) == 3


def test_a_resend_is_the_same_public_tick_with_the_observations_of_those_still_waited_for_only() -> None:
    core, _port, _clock, _pacing = start(scenario(n=3))
    t = core.open_tick()
    first, _ = core.tick_message(t, {}, core.roster())
    again, obs = core.tick_message(t, {}, ["w3"])
    assert list(obs) == ["w3"] and obs["w3"].to == "w3"
    assert again == first  # the tick itself is the same for everybody, sent again


async def test_every_tick_of_a_run_is_public_and_a_resend_goes_with_the_waited_for_observation_only() -> None:
    core, port, clock, pacing = start(scenario(n=3, max_ticks=4))
    port.lose_first = {"w2"}
    await run_lockstep(core, port, clock, pacing, Stop())
    assert [(t, names) for t, names, _ in port.publishes][:2] == [(1, ["w1", "w2", "w3"]), (1, ["w2"])]
    assert all(set(msgspec.msgpack.decode(encode(tick))) <= TICK_FIELDS for tick in port.ticks)


# ---------------------------------------------------------------- faults changed live


def _op(cls: Any, **fields: Any) -> Any:
    return cls(run=RUN, sender="operator", inc=0, seq=0, tick=0, **fields)


async def test_faults_changed_live_reach_every_injector_and_the_ledger_from_the_next_tick_on() -> None:
    from protocol.messages import KillCreature, RestartCreature, SetFaults

    creatures = [
        {"name": f"w{i}", "kind": "wanderer", "x": -100 + 60 * i, "y": 0, "chirp_every": 2} for i in range(1, 4)
    ]
    sc = parse_scenario({"name": "t", "radius": 300, "max_ticks": 40, "creatures": creatures})
    core, port, clock, pacing = start(sc)
    at = {10: _op(SetFaults, loss=1.0), 12: _op(KillCreature, creature="w3"), 15: _op(RestartCreature, creature="w3")}
    at[25] = _op(SetFaults, latency_lo=2, latency_hi=3)
    published = port.publish_tick

    def publish_tick(tick: Tick, obs: Mapping[str, Observation]) -> None:
        published(tick, obs)
        if tick.tick in at:  # an operator's command, taken while the creatures work, as the service takes it
            cmd = at.pop(tick.tick)
            core.validate(cmd)
            core.accept(cmd)

    port.publish_tick = publish_tick  # type: ignore[method-assign]
    await run_lockstep(core, port, clock, pacing, Stop())
    verdicts, _ = core.end("max_ticks")

    assert [t.tick for t in port.ticks if t.faults is None] == list(range(1, 11))
    assert [p.start for p in port.ticks[-1].faults.phases] == [11, 26]  # type: ignore[union-attr]
    assert [f.tick for f in port.frames if f.faults is not None] == [11, 26]
    assert port.procs == [("kill", "w3", 0), ("restart", "w3", 2)]
    assert [(e.kind, e.tick) for e in core.events if e.creature in ("w3", "operator")] == [
        ("faults_changed", 11),
        ("killed", 13),
        ("restarted", 16),
        ("faults_changed", 26),
    ]
    # Nothing sent while every link lost everything was handed over; what was sent before and after was.
    ledger = core.ledger
    sent_at = [ledger.sent[(m.sender, m.inc, m.seq)].tick for ids in ledger.delivered.values() for m in ids]
    assert sent_at and not [t for t in sent_at if 11 <= t < 26]
    assert min(sent_at) < 11 and max(sent_at) >= 26
    assert len([k for k, s in ledger.sent.items() if 11 <= s.tick < 26]) > 5
    # The world's ledger, on the changed plan, finds every receiver's deliveries right.
    assert verdicts.failed == [] and verdicts.checked["rf_delivery"] > 0
    summary = core.summary("max_ticks", Timing(), 0)
    assert summary.faults.phases == core.plan.phases and summary.faults.loss == 0.0


def test_a_live_fault_command_naming_what_is_not_there_is_refused() -> None:
    import pytest

    from protocol.messages import KillCreature, StartPartition
    from world_service.interventions import InterventionError

    core, *_ = start(scenario(n=2))
    with pytest.raises(InterventionError, match="no creature named 'w9'"):
        core.validate(_op(StartPartition, groups=[["w1"], ["w9"]], ticks=5))
    with pytest.raises(InterventionError, match="a creature is in two groups"):
        core.validate(_op(StartPartition, groups=[["w1"], ["w1", "w2"]], ticks=5))
    core.killed("w2", 1)
    with pytest.raises(InterventionError, match="w2 is not alive"):
        core.validate(_op(KillCreature, creature="w2"))


def test_a_late_acts_motion_is_lost_but_its_events_are_kept_once() -> None:
    from protocol.messages import Event

    core, port, _clock, _pacing = start(scenario())
    t = core.open_tick()
    cmds, _ = core.take_commands(t)
    out = core.tick_message(t, cmds, core.roster())
    act = port.loops["w1"].step(out.tick, out.obs["w1"], 0).act
    act = msgspec.structs.replace(act, events=[Event(tick=t, kind="task_started", creature="w1", object="C")])
    core.close_tick(t)  # w1's act has not come: on a wall clock the world does not wait for it
    core.take_commands(core.open_tick())
    core.on_act(act)
    core.on_act(act)  # a creature may repeat its act
    frame = core.close_tick(2)
    assert core.late_acts == 2
    # the late act is told once, by its tick, beside its own events; the repeat adds nothing
    assert [(e.kind, e.tick) for e in core.events] == [("late_act", 1), ("task_started", 1)]
    assert [(e.kind, e.tick) for e in frame.events] == [("late_act", 1), ("task_started", 1)]
    assert core.state.tick == 2 and core.members["w1"].acted == 1


def test_a_ticks_frame_made_after_the_next_tick_began_shows_what_its_step_left() -> None:
    import pytest

    from protocol.errors import CoopError

    core, port, *_ = start(scenario(n=2))
    twin, twin_port, *_ = start(scenario(n=2))
    for c, p in ((core, port), (twin, twin_port)):
        t = c.open_tick()
        cmds, _ = c.take_commands(t)
        out = c.tick_message(t, cmds, c.roster())
        for name, o in out.obs.items():
            c.on_act(p.loops[name].step(out.tick, o, 0).act)
    expected = twin.close_tick(1)
    core.step_tick(1)
    core.take_commands(core.open_tick())
    core.killed("w2", 2)  # the next tick's kill, carried out before the tick loop makes tick 1's frame
    frame = core.frame_of_step()
    assert frame == expected  # the same bodies, events and digest as a frame made at once
    assert [b.alive for b in frame.bodies] == [True, True]
    with pytest.raises(CoopError, match="no tick stepped"):
        core.frame_of_step()


async def test_with_a_radio_range_each_creature_is_owed_only_what_was_sent_where_it_could_hear() -> None:
    creatures = [
        {"name": n, "kind": "wanderer", "x": x, "y": 0, "chirp_every": 1}
        for n, x in (("w1", -40), ("w2", 20), ("w3", 250))
    ]
    sc = parse_scenario(
        {"name": "t", "radius": 300, "max_ticks": 6, "creatures": creatures, "faults": {"radio": {"range": 100}}}
    )
    core, port, clock, pacing = start(sc)
    seen: list[tuple[int, dict[str, Observation]]] = []
    publish = port.publish_tick

    def publish_tick(tick: Tick, obs: Mapping[str, Observation]) -> None:
        seen.append((tick.tick, dict(obs)))
        publish(tick, obs)

    port.publish_tick = publish_tick  # type: ignore[method-assign]
    await run_lockstep(core, port, clock, pacing, Stop())
    owed = {(t, n): sorted((r.sender, r.first, r.count) for r in o.owed) for t, obs in seen for n, o in obs.items()}
    # Each chirps once a tick; what it sent at t - 1 is owed at t to those in range, and w3 is out of everyone's.
    assert owed[(1, "w1")] == owed[(1, "w3")] == []
    for t in range(2, 7):
        assert [s for s, _first, count in owed[(t, "w1")] if count == 1] == ["w2"], t
        assert [s for s, *_ in owed[(t, "w2")]] == ["w1"] and owed[(t, "w3")] == []
    assert [first for _s, first, _c in (owed[(t, "w1")][0] for t in range(2, 7))] == [0, 1, 2, 3, 4]


def test_the_worlds_fault_commands_are_the_protocols() -> None:
    from typing import get_args

    from protocol.messages import FaultCommand
    from world_service.commands import FAULT_COMMANDS

    assert set(FAULT_COMMANDS) == set(get_args(FaultCommand))


async def test_robot_faults_changed_live_hold_from_the_next_tick_until_the_next_change() -> None:
    from protocol.messages import SetRobotFaults

    creatures = [{"name": f"w{i}", "kind": "wanderer", "x": -100 + 60 * i, "y": 0} for i in range(1, 3)]
    sc = parse_scenario({"name": "t", "radius": 300, "max_ticks": 40, "creatures": creatures})
    core, port, clock, pacing = start(sc)
    at = {10: _op(SetRobotFaults, specs=["drift=20", "w1:slip=0.9"]), 25: _op(SetRobotFaults, specs=[])}
    published = port.publish_tick

    def publish_tick(tick: Tick, obs: Mapping[str, Observation]) -> None:
        published(tick, obs)
        if tick.tick in at:
            cmd = at.pop(tick.tick)
            core.validate(cmd)
            core.accept(cmd)

    port.publish_tick = publish_tick  # type: ignore[method-assign]
    await run_lockstep(core, port, clock, pacing, Stop())
    changed = [(e.tick, e.reason) for e in core.events if e.kind == "faults_changed"]
    assert changed == [(11, "robot drift=20;w1:slip=0.9"), (26, "robot none")]
    faults = [(e.tick, e.creature, e.reason) for e in core.events if e.kind == "robot_fault"]
    assert faults and all(11 <= t < 26 for t, _, _ in faults)
    assert {(c, k) for _, c, k in faults if k == "slip"} == {("w1", "slip")}  # w1's own setting alone
    assert {c for _, c, k in faults if k == "drift"} == {"w1", "w2"}
    assert [p.start for p in core.plan.robot.phases] == [11, 26]


def test_a_live_robot_fault_naming_an_unknown_creature_or_key_is_refused() -> None:
    import pytest

    from protocol.messages import SetRobotFaults
    from world_service.interventions import InterventionError

    core, *_ = start(scenario(n=2))
    with pytest.raises(InterventionError, match="no creature named 'w9'"):
        core.validate(_op(SetRobotFaults, specs=["w9:slip=0.1"]))
    with pytest.raises(InterventionError, match="bogus"):
        core.validate(_op(SetRobotFaults, specs=["bogus=1"]))


def _env(tick: int = 0) -> dict[str, Any]:
    return {"run": RUN, "sender": "operator", "inc": 0, "seq": 1, "tick": tick}


async def test_a_paused_world_opens_no_tick_until_the_operator_lets_it_continue() -> None:
    core, port, clock, pacing = start(scenario(max_ticks=4))
    stop = Stop()
    core.accept(Pause(**_env()))
    clock.call_at(30.0, lambda: (core.accept(Continue(**_env())), stop.wake.set()))
    outcome, _ = await run_lockstep(core, port, clock, pacing, stop)
    assert outcome == "max_ticks"
    assert [(t, at) for t, _, at in port.publishes] == [(1, 30.0), (2, 30.0), (3, 30.0), (4, 30.0)]
    assert [(e.tick, e.kind) for e in core.events if e.kind in ("paused", "resumed")] == [(0, "paused"), (0, "resumed")]


async def test_a_pause_on_a_wall_clock_shifts_the_schedule_by_the_time_held() -> None:
    core, port, clock, pacing = start(scenario(max_ticks=4), realtime_hz=10.0)
    stop = Stop()
    clock.call_at(0.15, lambda: core.accept(Pause(**_env())))
    clock.call_at(5.0, lambda: (core.accept(Continue(**_env())), stop.wake.set()))
    await run_lockstep(core, port, clock, pacing, stop)
    # Paused while tick 2 ran: tick 3 waits for Continue, then ticks go on 0.1 s apart from where they were.
    assert [round(at, 6) for _, _, at in port.publishes] == [0.0, 0.1, 5.0, 5.1]


def test_a_second_pause_is_no_news_and_pause_and_continue_never_reach_a_creature() -> None:
    core = WorldCore(scenario(), 1, RUN)
    core.accept(Pause(**_env()))
    core.accept(Pause(**_env()))
    assert core.paused and [e.kind for e in core.events] == ["paused"]
    core.validate(Continue(**_env()))  # nothing to check: it names nothing
    core.accept(Continue(**_env()))
    assert not core.paused and core.pending_cmds == []


def test_the_operators_link_holds_creature_commands_for_its_next_window_but_not_interventions() -> None:
    sc = parse_scenario(
        {
            "name": "t",
            "radius": 300,
            "max_ticks": 100,
            "creatures": [{"name": "r1", "kind": "retriever", "x": 0, "y": 0}],
            "objects": [{"name": "C", "shape": "cylinder", "size": 5, "x": 100, "y": 0}],
            "commands": [
                {"tick": 3, "cmd": "retrieve", "creature": "r1", "object": "C"},
                {"tick": 3, "cmd": "move-object", "object": "C", "x": 120, "y": 0},
            ],
            "operator": {"every": 40, "delay": 5},
        }
    )
    core = WorldCore(sc, 1, RUN)
    got = {}
    for t in range(1, 42):
        core.tick = t
        cmds, refused = core.take_commands(t)
        assert refused == []
        got[t] = [type(c).__name__ for cs in cmds.values() for c in cs]
        if t == 20:
            assert not core.finished  # no task yet, but a command still on the link
    assert [t for t, names in got.items() if names] == [40]  # sent at 3, 5 late: the window at 40
    assert got[40] == ["Retrieve"]
    [held] = [e for e in core.events if e.kind == "uplink_held"]
    assert (held.tick, held.creature, held.reason, held.hops) == (3, "r1", "retrieve", 37)
    assert [e.tick for e in core.events if e.kind == "intervention"] == [3]  # the world is the experiment's


def test_the_link_delivers_at_the_first_window_after_the_delay() -> None:
    link = OperatorLink(every=40, delay=5)
    assert [link.due(t) for t in (0, 1, 35, 36, 40)] == [40, 40, 40, 80, 80]
    assert OperatorLink(delay=7).due(3) == 10 and OperatorLink().due(3) == 3
    assert OperatorLink(every=10).due(10) == 10
