"""The command line's notations: one parser each, and each error names the bad value and the option."""

from __future__ import annotations

import pytest

from protocol.errors import ScenarioError
from protocol.notation import OPEN_END, format_range, parse_list, parse_probability, parse_range, parse_seeds


def test_a_range_is_one_value_or_both_ends_included() -> None:
    assert parse_range("3", "--latency") == (3, 3)
    assert parse_range("1..3", "--latency") == (1, 3)


def test_an_open_ended_range_may_leave_out_either_end() -> None:
    assert parse_range("40..", "--ticks", minimum=0, open_ended=True) == (40, OPEN_END)
    assert parse_range("..9", "--ticks", minimum=0, open_ended=True) == (0, 9)


@pytest.mark.parametrize(
    ("text", "kwargs", "message"),
    [
        ("x", {}, "--latency: 'x' is not N or A..B"),
        ("3..", {}, "--latency: '3..' is not N or A..B"),
        ("3..1", {}, "--latency: '3..1' is an empty range"),
        ("0..2", {}, "--latency: '0..2' starts below 1"),
        ("-1..2", {"minimum": 0, "open_ended": True}, "--latency: '-1..2' starts below 0"),
    ],
)
def test_a_bad_range_is_refused_naming_the_value_and_the_option(
    text: str, kwargs: dict[str, object], message: str
) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_range(text, "--latency", **kwargs)  # type: ignore[arg-type]
    assert str(err.value) == message


def test_a_range_reads_back_what_it_formats() -> None:
    for lo, hi in ((1, 1), (2, 8)):
        assert parse_range(format_range(lo, hi), "--latency") == (lo, hi)


def test_a_list_keeps_its_order_drops_repeats_and_must_name_a_value() -> None:
    assert parse_list("0.2, 0,0.2", "--loss", parse_probability) == [0.2, 0.0]
    with pytest.raises(ScenarioError) as err:
        parse_list(" , ", "--loss", parse_probability)
    assert str(err.value) == "--loss: ' , ' names no values"


def test_seeds_expand_their_ranges_in_order_without_repeats() -> None:
    assert parse_seeds("3..5,1,4") == [3, 4, 5, 1]
    assert parse_seeds("0") == [0]


@pytest.mark.parametrize(
    ("text", "message"), [("lots", "--dup: 'lots' is not a number"), ("1.5", "--dup: 1.5 is outside 0..1")]
)
def test_a_probability_outside_0_to_1_or_not_a_number_is_refused(text: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_probability(text, "--dup")
    assert str(err.value) == message
