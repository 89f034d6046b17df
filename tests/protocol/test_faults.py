"""Fault decisions are a pure function of the message and the receiver."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.faults import FaultPlan, LinkFaults, Partition, cut_by_partition, decide


def test_the_same_message_and_receiver_always_get_the_same_decision() -> None:
    plan = FaultPlan(loss=0.3, latency=(1, 5), dup=0.2)
    a = [decide(plan, 7, "chirp", "w1", 1, seq, "w2", 10) for seq in range(200)]
    b = [decide(plan, 7, "chirp", "w1", 1, seq, "w2", 10) for seq in range(200)]
    assert a == b


def test_another_seed_gives_another_schedule() -> None:
    plan = FaultPlan(loss=0.3, latency=(1, 5))
    a = [decide(plan, 1, "chirp", "w1", 1, seq, "w2", 10) for seq in range(100)]
    b = [decide(plan, 2, "chirp", "w1", 1, seq, "w2", 10) for seq in range(100)]
    assert a != b


def test_loss_probability_is_honoured_over_many_messages() -> None:
    plan = FaultPlan(loss=0.25)
    dropped = sum(decide(plan, 3, "chirp", "w1", 1, seq, "w2", 0).dropped for seq in range(20_000))
    assert 0.23 < dropped / 20_000 < 0.27


def test_latency_stays_within_its_range_and_covers_it() -> None:
    plan = FaultPlan(latency=(2, 4))
    dues = {decide(plan, 3, "chirp", "w1", 1, seq, "w2", 100).due[0] - 100 for seq in range(2000)}
    assert dues == {2, 3, 4}


def test_a_duplicated_message_is_due_twice() -> None:
    plan = FaultPlan(dup=1.0, latency=(1, 3))
    d = decide(plan, 3, "chirp", "w1", 1, 0, "w2", 5)
    assert d.cause == "duplicate" and len(d.due) == 2 and all(6 <= t <= 8 for t in d.due)


def test_a_kind_can_have_its_own_faults() -> None:
    plan = FaultPlan(loss=0.0, kinds={"help_req": LinkFaults(loss=1.0)})
    assert decide(plan, 1, "help_req", "r3", 1, 0, "r2", 1).dropped
    assert not decide(plan, 1, "chirp", "r3", 1, 0, "r2", 1).dropped


def test_a_partition_cuts_both_ways_only_while_it_lasts() -> None:
    parts = [Partition(start=10, end=20, groups=[["b1", "b2"], ["r1", "r2"]])]
    assert cut_by_partition(parts, "b1", "r1", 10)
    assert cut_by_partition(parts, "r2", "b2", 19)
    assert not cut_by_partition(parts, "b1", "b2", 15)
    assert not cut_by_partition(parts, "b1", "r1", 20)
    assert not cut_by_partition(parts, "b1", "r3", 15)


def test_a_one_way_partition_silences_only_its_first_group() -> None:
    parts = [Partition(start=0, end=100, groups=[["b1"], ["r1"]], oneway=True)]
    assert cut_by_partition(parts, "b1", "r1", 5)
    assert not cut_by_partition(parts, "r1", "b1", 5)


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**31),
    seq=st.integers(0, 10**6),
    loss=st.floats(0, 1),
    tick=st.integers(0, 10**5),
    lo=st.integers(1, 5),
    extra=st.integers(0, 5),
    dup=st.floats(0, 1),
)
def test_every_decision_delivers_after_the_send_tick_or_drops(
    seed: int, seq: int, loss: float, tick: int, lo: int, extra: int, dup: float
) -> None:
    plan = FaultPlan(loss=loss, latency=(lo, lo + extra), dup=dup)
    d = decide(plan, seed, "chirp", "a", 1, seq, "b", tick)
    assert d.dropped == (d.cause == "loss")
    assert all(tick + lo <= t <= tick + lo + extra for t in d.due)
    assert len(d.due) in (0, 1, 2)
