"""Each creature hears only its own observation: over a real fleet, and in the shell that pairs it with its tick."""

from __future__ import annotations

import asyncio
import signal
import threading
from pathlib import Path
from typing import Any

import msgspec
import pytest
from fleet import background_run, descendants_of_run, registered_run, wait_for

from coop_actors.process import CreatureOptions, _Shell
from protocol.codec import encode, obs_codec, tick_codec
from protocol.keys import Keys
from protocol.messages import Act, Msg, Observation, RunEnd, Tick
from protocol.scenario import Scenario, parse_scenario
from protocol.transport import HANDOFF_LIMIT, Handoff, Inbox, MonotonicClock, RejectCounter

TICK_FIELDS = {"type", "run", "sender", "inc", "seq", "tick", "sent", "roster"}


def _observations_in(value: Any) -> int:
    """How many encoded observations a decoded msgpack value holds, at any depth."""
    if isinstance(value, dict):
        here = 1 if value.get("type") == "obs" or "obs" in value else 0
        return here + sum(_observations_in(v) for v in value.values())
    if isinstance(value, list):
        return sum(_observations_in(v) for v in value)
    return 0


@pytest.mark.integration
def test_a_creature_hears_no_other_creatures_observation_on_any_key_it_listens_to(tmp_path: Path) -> None:
    import zenoh

    from protocol.transport import client_config

    listened = asyncio.run(_shell_subscriptions())  # what a creature's shell really declares, for a run named RUN
    with background_run("swarm", "--max-ticks", "200000", "--no-trace", workdir=tmp_path) as proc:
        info = wait_for(lambda: registered_run(proc.pid), 20, "the run to register")
        run_id, keys = info["run_id"], Keys(info["run_id"])
        mine = [key.replace(RUN, run_id) for key in listened]
        assert keys.tick in mine and keys.obs("w1") in mine
        heard: dict[str, list[tuple[str, bytes]]] = {key: [] for key in [*mine, keys.obs_all]}
        lock = threading.Lock()

        def keep(channel: str) -> Any:
            def callback(sample: zenoh.Sample) -> None:  # Zenoh's thread: copy out, nothing more
                with lock:
                    heard[channel].append((str(sample.key_expr), sample.payload.to_bytes()))

            return callback

        with zenoh.open(client_config([info["endpoint"]])) as session:
            # What w1's process subscribes to, and (to show observations do flow) every creature's key.
            subs = [session.declare_subscriber(key, keep(key)) for key in heard]
            wait_for(lambda: len(heard[keys.tick]) >= 100 and heard[keys.obs("w1")], 20, "100 ticks and w1's views")
            for sub in subs:
                sub.undeclare()
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
    assert descendants_of_run(run_id) == []

    assert all(isinstance(tick_codec.decode(data, run_id), Tick) for _, data in heard[keys.tick])
    for _, data in heard[keys.tick]:
        raw = msgspec.msgpack.decode(data)
        assert set(raw) <= TICK_FIELDS and _observations_in(raw) == 0
    for key in mine:
        if key != keys.obs("w1"):
            assert all(_observations_in(msgspec.msgpack.decode(data)) == 0 for _, data in heard[key]), key
    assert {(k, obs_codec.decode(data, run_id).to) for k, data in heard[keys.obs("w1")]} == {(keys.obs("w1"), "w1")}
    # The world does send every creature its observation, each on the key that names it.
    everyone = [(key, obs_codec.decode(data, run_id)) for key, data in heard[keys.obs_all]]
    assert {o.to for _, o in everyone} == {"w1", "w2", "w3", "w4", "w5"}
    assert all(key == keys.obs(o.to or "") for key, o in everyone)


# ---------------------------------------------------------------- the shell's pairing of tick and observation

RUN = "iso-1-000000"


class _Sample:
    """Just what a Handoff reads of a Zenoh sample."""

    def __init__(self, key: str, data: bytes) -> None:
        self.key_expr = key
        self.payload = self
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class _Bus:
    """What the creature shell uses of a Bus, with the real hand-offs, fed by the test instead of by Zenoh."""

    def __init__(self) -> None:
        self.loop = asyncio.get_running_loop()
        self.handoff_overflow = 0
        self.rejects = RejectCounter()
        self.subs: dict[str, Handoff] = {}
        self.puts: list[tuple[str, Any]] = []

    def subscribe(self, key: str, codec: Any, handler: Any, sender_from_key: Any = None) -> Handoff:
        inbox = Inbox(codec, RUN, self.rejects, handler, sender_from_key)
        self.subs[key] = Handoff(self, inbox.offer, HANDOFF_LIMIT)
        return self.subs[key]

    def put(self, key: str, msg: Any, express: bool = True) -> int:
        self.puts.append((key, msg))
        return 0

    def put_bytes(self, key: str, data: bytes, express: bool = True) -> None:
        self.puts.append((key, data))

    def declare_token(self, key: str) -> None:
        pass

    def send(self, key: str, msg: Msg | bytes) -> None:
        self.subs[key](_Sample(key, msg if isinstance(msg, bytes) else encode(msg)))  # type: ignore[arg-type]

    def acts(self) -> list[int]:
        return [m.tick for _, m in self.puts if isinstance(m, Act)]


def _scenario() -> Scenario:
    creatures = [{"name": n, "kind": "wanderer", "x": x, "y": 0} for n, x in (("w1", -100), ("w2", 100))]
    return parse_scenario({"name": "iso", "radius": 300, "max_ticks": 100, "creatures": creatures})


def _tick(t: int) -> Tick:
    return Tick(run=RUN, sender="world", inc=0, seq=t, tick=t, roster=["w1", "w2"])


def _obs(t: int, to: str = "w1") -> Observation:
    return Observation(run=RUN, sender="world", inc=0, seq=t, tick=t, x=-100, y=0, heading=0, speed=0, to=to)


async def _settle() -> None:
    for _ in range(50):
        await asyncio.sleep(0)


async def _shell() -> tuple[_Bus, Keys, asyncio.Task[None]]:
    bus = _Bus()
    shell = _Shell(CreatureOptions(RUN, "w1", 1, 1, []), _scenario(), bus, MonotonicClock())  # type: ignore[arg-type]
    task = asyncio.create_task(shell.run())
    await _settle()
    return bus, Keys(RUN), task


async def _end(bus: _Bus, keys: Keys, task: asyncio.Task[None]) -> None:
    bus.send(keys.tick, RunEnd(run=RUN, sender="world", inc=0, seq=0, tick=0))
    await asyncio.wait_for(task, 5)


async def _shell_subscriptions() -> list[str]:
    """The keys a creature's shell subscribes to, as it declares them."""
    bus, keys, task = await _shell()
    await _end(bus, keys, task)
    return list(bus.subs)


async def test_the_shell_acts_on_a_tick_only_once_it_holds_its_observation_too_whichever_comes_first() -> None:
    bus, keys, task = await _shell()
    bus.send(keys.obs("w1"), _obs(1))
    await _settle()
    assert bus.acts() == []  # an observation alone: its tick is still to come
    bus.send(keys.tick, _tick(1))
    await _settle()
    assert bus.acts() == [1]
    bus.send(keys.tick, _tick(2))
    await _settle()
    assert bus.acts() == [1]  # a tick alone: its observation is still to come, and wakes the loop itself
    bus.send(keys.obs("w1"), _obs(2))
    await _settle()
    assert bus.acts() == [1, 2]
    await _end(bus, keys, task)


async def test_a_bad_or_misaddressed_observation_is_counted_and_the_creature_lives_on() -> None:
    bus, keys, task = await _shell()
    bus.send(keys.tick, _tick(1))
    bus.send(keys.obs("w1"), b"\xc1 not msgpack")
    bus.send(keys.obs("w1"), _obs(1, to="w2"))
    await _settle()
    assert bus.acts() == [] and not task.done()
    assert bus.rejects.by_reason == {"obs:malformed": 1, "obs:wrong_receiver": 1}
    bus.send(keys.obs("w1"), _obs(1))
    await _settle()
    assert bus.acts() == [1]
    await _end(bus, keys, task)


async def test_an_observation_sent_again_for_a_tick_acted_on_repeats_the_act_and_a_tick_alone_does_not() -> None:
    bus, keys, task = await _shell()
    bus.send(keys.obs("w1"), _obs(1))
    bus.send(keys.tick, _tick(1))
    await _settle()
    bus.send(keys.tick, _tick(1))  # the world resending tick 1 to somebody else
    await _settle()
    assert bus.acts() == [1]
    bus.send(keys.obs("w1"), _obs(1))  # and to us: our act was missed
    bus.send(keys.tick, _tick(1))
    await _settle()
    assert bus.acts() == [1, 1]
    await _end(bus, keys, task)
