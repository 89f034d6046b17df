"""The command line's notations: one parser each, and each error names the bad value and the option."""

from __future__ import annotations

import pytest

from protocol.errors import ScenarioError
from protocol.faults import LinkFaults
from protocol.notation import (
    OPEN_END,
    format_kind,
    format_probability,
    format_range,
    normal_kind,
    parse_kind,
    parse_kinds,
    parse_list,
    parse_probability,
    parse_range,
    parse_seeds,
)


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


def test_a_range_may_be_capped_at_a_maximum() -> None:
    assert parse_range("1..1000", "--latency", maximum=1000) == (1, 1000)
    with pytest.raises(ScenarioError) as err:
        parse_range("2..1001", "--latency", maximum=1000)
    assert str(err.value) == "--latency: '2..1001' ends above 1000"


def test_a_probability_is_spelled_so_that_it_reads_back_exactly() -> None:
    for p in (0.0, 0.3, 1.0, 0.1234567891, 1e-9):
        assert parse_probability(format_probability(p), "--loss") == p
    assert [format_probability(p) for p in (0.0, 0.3, 1.0)] == ["0", "0.3", "1"]


def test_a_kind_spec_names_the_kind_and_the_faults_it_adds() -> None:
    assert parse_kind("help_req:loss=0.5") == ("help_req", LinkFaults(loss=0.5))
    assert parse_kind(" locate_reply:latency=2..6, dup=0.1,reorder=0.25 ") == (
        "locate_reply",
        LinkFaults(latency=(2, 6), dup=0.1, reorder=0.25),
    )
    assert parse_kind("chirp:latency=3") == ("chirp", LinkFaults(latency=(3, 3)))


def test_a_kind_spec_reads_back_in_one_canonical_spelling() -> None:
    assert normal_kind("help_req:reorder=0.2,loss=0.50") == "help_req:loss=0.5,reorder=0.2"
    assert normal_kind("chirp:dup=0.1,latency=1..3") == "chirp:latency=1..3,dup=0.1"
    assert normal_kind("chirp:loss=0") == "chirp:loss=0"
    for spec in ("help_req:loss=0.5", "locate_req:loss=0.1,latency=2..4,dup=0.2,reorder=0.3"):
        assert format_kind(*parse_kind(spec)) == spec


KINDS = (
    "chirp, locate_req, locate_reply, help_req, help_claim, help_confirm, help_progress, help_done, help_cancel,"
    " task_note, map_report"
)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("help_req", "--kind 'help_req': expected KIND:key=value[,key=value], e.g. help_req:loss=0.5"),
        (":loss=1", "--kind ':loss=1': expected KIND:key=value[,key=value], e.g. help_req:loss=0.5"),
        ("help_requ:loss=1", f"--kind 'help_requ:loss=1': 'help_requ' is not an RF message kind ({KINDS})"),
        ("help_req:", "--kind 'help_req:': names no faults, e.g. help_req:loss=0.5"),
        ("help_req:loss", "--kind 'help_req:loss': 'loss' is not key=value"),
        ("help_req:drop=1", "--kind 'help_req:drop=1': 'drop' is not one of loss, latency, dup, reorder"),
        ("help_req:loss=2", "--kind 'help_req:loss=2' loss: 2.0 is outside 0..1"),
        ("help_req:dup=many", "--kind 'help_req:dup=many' dup: 'many' is not a number"),
        ("help_req:latency=3..1", "--kind 'help_req:latency=3..1' latency: '3..1' is an empty range"),
        ("help_req:latency=0..2", "--kind 'help_req:latency=0..2' latency: '0..2' starts below 1"),
        ("help_req:latency=1..2000", "--kind 'help_req:latency=1..2000' latency: '1..2000' ends above 1000"),
        ("help_req:loss=0.1,loss=0.2", "--kind 'help_req:loss=0.1,loss=0.2': loss is given twice"),
    ],
)
def test_a_bad_kind_spec_is_refused_naming_the_spec_and_what_is_wrong(spec: str, message: str) -> None:
    with pytest.raises(ScenarioError) as err:
        parse_kind(spec)
    assert str(err.value) == message


def test_several_kind_specs_make_the_plans_kinds_and_a_kind_may_be_given_once() -> None:
    assert parse_kinds(["help_req:loss=0.5", "chirp:dup=0.1"]) == {
        "help_req": LinkFaults(loss=0.5),
        "chirp": LinkFaults(dup=0.1),
    }
    with pytest.raises(ScenarioError) as err:
        parse_kinds(["help_req:loss=0.5", "help_req:dup=0.1"])
    assert str(err.value) == "--kind 'help_req:dup=0.1': help_req is given twice (put all its faults in one --kind)"
