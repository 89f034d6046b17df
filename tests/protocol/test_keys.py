"""Every key lives under coop/<run_id>/ and names its publisher."""

from __future__ import annotations

import pytest

from protocol.errors import KeySchemeError
from protocol.keys import Keys


def test_every_key_is_under_the_run_prefix() -> None:
    k = Keys("paper-1-abc123")
    for key in (
        k.tick,
        k.obs("r1"),
        k.act("r1"),
        k.rf("r1", "chirp"),
        k.rf_all,
        k.alive("r1"),
        k.cmd,
        k.proc,
        k.trace_world,
        k.trace_faults("r1"),
    ):
        assert key.startswith("coop/paper-1-abc123/")


def test_a_creature_publishes_only_under_keys_that_name_it() -> None:
    k = Keys("run-1")
    assert k.rf("r3", "help_req") == "coop/run-1/rf/r3/help_req"
    assert k.act("r3") == "coop/run-1/act/r3"
    assert k.sender_in_rf(k.rf("r3", "chirp")) == "r3"


@pytest.mark.parametrize("bad", ["", "Paper", "a/b", "*", "x" * 41, "-lead"])
def test_a_run_id_that_cannot_stand_in_a_key_is_refused(bad: str) -> None:
    with pytest.raises(KeySchemeError, match="run id"):
        Keys(bad)


@pytest.mark.parametrize("bad", ["", "r/1", "**", "1abc", "a" * 25])
def test_a_name_that_cannot_stand_in_a_key_is_refused(bad: str) -> None:
    with pytest.raises(KeySchemeError, match="name"):
        Keys("run-1").act(bad)
