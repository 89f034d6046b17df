"""A secure run's router enforces the run's policy: a creature's certificate confines it to its own keys.

Each test sends what the policy forbids and then, on the same session, something it allows (a
marker). One link keeps its order, so once the marker has arrived anything forwarded before it
would have arrived too: waiting for the marker is the synchronisation, not a sleep.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
import zenoh
from fleet import COOP, router_on_free_port

from coop_actors.keys import make_keys
from protocol.keys import Keys
from protocol.transport import client_config

pytestmark = pytest.mark.integration

RUN = "acl-test"
K = Keys(RUN)
DEADLINE_S = 10.0


@pytest.fixture
def policed(tmp_path: Path) -> Iterator[Callable[[str], zenoh.Session]]:
    """A router enforcing the run's policy for creatures r2 and r3; a function opening a session as a role."""
    keys = tmp_path / "keys"
    make_keys(keys, ["r2", "r3"], ["localhost", "127.0.0.1"])
    config = str(keys / "router.json5")
    sessions: list[zenoh.Session] = []

    def argv(endpoint: str) -> list[str]:
        return [*COOP, "router", "--listen", endpoint, "--zenoh-config", config, "--run-id", RUN, "--acl", "r2,r3"]

    with router_on_free_port(argv, "tls") as (_, endpoint):

        def session_as(role: str) -> zenoh.Session:
            s = zenoh.open(client_config([endpoint], str(keys / f"{role}.json5")))
            sessions.append(s)
            return s

        try:
            yield session_as
        finally:
            for s in sessions:
                s.close()  # type: ignore[no-untyped-call]


def _heard_until_marker(
    sender: zenoh.Session, listener: zenoh.Session, pattern: str | list[str], forged: list[str], marker: str
) -> list[str]:
    """Keys the listener heard on the patterns while sender put on forged then marker, until the marker came."""
    heard: list[str] = []
    patterns = [pattern] if isinstance(pattern, str) else pattern
    subs = [listener.declare_subscriber(p, lambda s: heard.append(str(s.key_expr))) for p in patterns]
    deadline = time.monotonic() + DEADLINE_S
    try:
        while marker not in heard and time.monotonic() < deadline:
            for key in forged:
                sender.put(key, b"forged")
            sender.put(marker, b"marker")
            time.sleep(0.02)  # a resend interval while the subscription reaches the router, not synchronisation
    finally:
        for sub in subs:
            sub.undeclare()  # type: ignore[no-untyped-call]
    assert marker in heard, f"the allowed put on {marker} never arrived"
    return heard


def test_a_put_as_another_creature_reaches_neither_the_world_nor_a_creature(
    policed: Callable[[str], zenoh.Session],
) -> None:
    r2, world, r3 = policed("r2"), policed("world"), policed("r3")
    forged = [K.act("r3"), K.rf("r3", "chirp")]
    at_world = _heard_until_marker(r2, world, K.act_all, forged, K.act("r2"))
    at_r3 = _heard_until_marker(r2, r3, K.rf_all, forged, K.rf("r2", "chirp"))
    assert K.act("r3") not in at_world
    assert K.rf("r3", "chirp") not in at_r3


def test_a_subscription_to_another_creatures_observation_receives_nothing(
    policed: Callable[[str], zenoh.Session],
) -> None:
    world, r2 = policed("world"), policed("r2")
    # A subscription to every observation is refused whole; one to r3's alone hears nothing of it.
    heard = _heard_until_marker(world, r2, [K.obs("r3"), K.obs_all, K.obs("r2")], [K.obs("r3")], K.obs("r2"))
    assert heard and set(heard) == {K.obs("r2")}


def test_a_creature_cannot_pose_as_the_world(policed: Callable[[str], zenoh.Session]) -> None:
    r2, r3, world = policed("r2"), policed("r3"), policed("world")
    heard = _heard_until_marker(r2, r3, [K.tick, K.obs("r3"), K.rf_all], [K.tick, K.obs("r3")], K.rf("r2", "chirp"))
    assert K.tick not in heard and K.obs("r3") not in heard
    # The world's own tick does reach r3: the policy denies the forger, not the key.
    assert K.tick in _heard_until_marker(world, r3, K.tick, [], K.tick)


def _answered(asker: zenoh.Session, tries: int) -> bool:
    """Whether a query on ctl/cmd from this session gets the world's reply, in so many tries of 0.5 s."""
    for _ in range(tries):
        for reply in asker.get(K.cmd, payload=b"cmd", timeout=0.5):
            if reply.ok is not None:
                return True
    return False


def test_operator_commands_reach_the_world_only_with_the_operators_certificate(
    policed: Callable[[str], zenoh.Session],
) -> None:
    world = policed("world")
    queryable = world.declare_queryable(K.cmd, lambda q: q.reply(K.cmd, b"ok"))
    try:
        # Once the operator is answered the queryable is routed, so one more try is fair to the others.
        assert _answered(policed("operator"), tries=20)
        # A fresh session of the permitted role is answered within the tries the others get, so their
        # silence is the policy's, not a new session's wait for its routes.
        assert _answered(policed("operator"), tries=2)
        assert not _answered(policed("r2"), tries=2)
        assert not _answered(policed("recorder"), tries=2)
    finally:
        queryable.undeclare()  # type: ignore[no-untyped-call]


def test_the_recorder_hears_everything_and_says_nothing(policed: Callable[[str], zenoh.Session]) -> None:
    recorder, r2, r3 = policed("recorder"), policed("r2"), policed("r3")
    heard = _heard_until_marker(r2, recorder, f"{K.root}/**", [], K.rf("r2", "chirp"))
    assert K.rf("r2", "chirp") in heard
    said: list[str] = []
    sub = r3.declare_subscriber(K.rf_all, lambda s: said.append(str(s.key_expr)))
    try:
        # The recorder has no allowed put to mark its own link, so it forges before each of 20 of r2's
        # chirps: had the router forwarded one, some would arrive among the chirps.
        deadline = time.monotonic() + DEADLINE_S
        while said.count(K.rf("r2", "chirp")) < 20 and time.monotonic() < deadline:
            recorder.put(K.rf("r3", "chirp"), b"forged")
            r2.put(K.rf("r2", "chirp"), b"marker")
            time.sleep(0.02)  # a resend interval, not synchronisation
    finally:
        sub.undeclare()  # type: ignore[no-untyped-call]
    assert said.count(K.rf("r2", "chirp")) >= 20 and K.rf("r3", "chirp") not in said
