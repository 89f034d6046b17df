"""The command line as a new user meets it: bad usage is one line on stderr and exit 2, --run goes anywhere."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

import coop_actors.operator as operator
from coop_actors import CHILD_ROLES
from coop_actors.cli import build_parser, main
from coop_actors.operator import register_run
from coop_actors.run_text import EVENTS_SHOWN, print_summary
from coop_actors.wording import count
from protocol.control import CmdReply
from protocol.messages import Event
from protocol.summary import RunSummary


@pytest.fixture(autouse=True)
def _no_live_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Live runs register in a folder of the test's own, so none of this machine's is seen."""
    monkeypatch.setenv("XDG_RUNTIME_DIR", str(tmp_path))


def coop(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    """`coop ARGV` in this process: its exit code, stdout and stderr."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own exit, as the process would make it
        code = int(exc.code or 0)
    out = capsys.readouterr()
    return code, out.out, out.err


@pytest.mark.parametrize(
    "argv",
    [
        ["cmd", "--run", "ID", "retrieve", "r3", "X"],
        ["cmd", "retrieve", "r3", "X", "--run", "ID"],
        ["cmd", "retrieve", "--run", "ID", "r3", "X"],
        ["world", "heal", "--run", "ID"],
    ],
)
def test_run_is_taken_before_or_after_the_verb(argv: list[str]) -> None:
    assert build_parser().parse_args(argv).run == "ID"


def test_cmd_for_a_run_that_is_not_live_says_so_in_one_line_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = coop(["cmd", "retrieve", "r3", "X", "--run", "ID"], capsys)
    assert (code, out) == (2, "")
    assert err == "coop cmd: --run 'ID': no such live run on this machine (start one with coop run)\n"


def test_cmd_with_no_live_run_says_to_start_one_and_exits_2(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = coop(["cmd", "retrieve", "r3", "X"], capsys)
    assert (code, out) == (2, "")
    assert err.startswith("coop cmd: no live run on this machine (start one with coop run") and err.count("\n") == 1


def test_a_command_the_world_refuses_is_one_line_on_stderr_and_exits_2(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    register_run("paper-1-000001", "tcp/127.0.0.1:1", os.getpid())
    refused = CmdReply(ok=False, tick=3, error="no creature named 'r9'")
    monkeypatch.setattr(operator, "send_command", lambda *_a, **_k: refused)
    code, out, err = coop(["cmd", "kill", "r9"], capsys)
    assert (code, out, err) == (2, "", "coop cmd kill: the world refused it: no creature named 'r9'\n")


@pytest.mark.parametrize("endpoint", ["garbage", "tcp/", "tcp/10.0.0.1", "bogus/10.0.0.1:7447"])
def test_join_names_a_bad_endpoint_in_one_line_and_exits_2(endpoint: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, err = coop(["join", endpoint, "--name", "r1"], capsys)
    assert (code, out) == (2, "")
    assert err.startswith(f"coop join: ENDPOINT {endpoint!r} is not a Zenoh endpoint: ") and err.count("\n") == 1
    assert "Json5Err" not in err


@pytest.mark.parametrize(
    ("argv", "line"),
    [
        (["run", "--seed", "abc"], "coop run: --seed: 'abc' is not a whole number"),
        (["run", "--realtime", "fast"], "coop run: --realtime: 'fast' is not a number"),
        (["run", "--bus", "bus"], "coop run: --bus: 'bus' is not one of router, peer, world"),
        (["faults", "paper", "--max-ticks", "many"], "coop faults: --max-ticks: 'many' is not a whole number"),
        (["faults", "replay"], "coop faults replay: the following arguments are required: DIR, RUN"),
        (["trace", "why", "t.mcap", "r1", "--tick", "x"], "coop trace why: --tick: 'x' is not a whole number"),
        (["cmd", "move", "r1", "left", "0"], "coop cmd move: x: 'left' is not a whole number"),
        (["join", "tcp/10.0.0.1:7447"], "coop join: the following arguments are required: --name"),
    ],
)
def test_bad_usage_is_one_line_on_stderr_and_exits_2(
    argv: list[str], line: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert coop(argv, capsys) == (2, "", line + "\n")


def test_an_unknown_verb_is_told_the_users_verbs_only(capsys: pytest.CaptureFixture[str]) -> None:
    code, _out, err = coop(["teleport"], capsys)
    assert code == 2 and err.startswith("coop: 'teleport' is not one of run, trace, ") and err.count("\n") == 1
    assert not any(re.search(rf"\b{verb}\b", err) for verb in CHILD_ROLES), err


def test_help_lists_the_users_verbs_and_not_the_launchers(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _err = coop(["--help"], capsys)
    listed = set(re.findall(r"^    (\S+)", out, re.M))  # the verbs' lines, each its name and its help
    [choices] = re.findall(r"\{([^}]*)\}", out.splitlines()[0])
    assert code == 0 and {"run", "trace", "faults", "cmd", "world", "join"} <= listed == set(choices.split(","))
    assert not listed & set(CHILD_ROLES)


@pytest.mark.parametrize("verb", CHILD_ROLES)
def test_the_launchers_verbs_still_parse(verb: str, capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _err = coop([verb, "--help"], capsys)
    assert code == 0 and out.startswith(f"usage: coop {verb} ")


def test_counts_agree_with_their_number() -> None:
    assert [count(1, "fault"), count(2, "fault"), count(0, "picture")] == ["1 fault", "2 faults", "0 pictures"]


def _summary(events: int, encounters: int, trace: str | None) -> RunSummary:
    story = [Event(tick=t, kind="located", creature="r3", object="Cylinder1") for t in range(events)]
    met = [Event(tick=t, kind="encounter", creature="r1", other="r2") for t in range(encounters)]
    return RunSummary(run_id="paper-1-000001", seed=1, events=story + met, trace=trace, reproduce="coop run paper")


def test_a_long_story_says_how_many_events_it_left_out_and_what_shows_them(
    capsys: pytest.CaptureFixture[str],
) -> None:
    print_summary(_summary(EVENTS_SHOWN + 7, 3, "traces/p.mcap"))
    out = capsys.readouterr().out
    assert out.count(" located ") == EVENTS_SHOWN
    assert "    ... 7 more events left out: coop trace show traces/p.mcap\n" in out
    assert "  3 encounters left out: coop trace show traces/p.mcap --kind encounter\n" in out


def test_a_story_without_a_trace_points_at_json(capsys: pytest.CaptureFixture[str]) -> None:
    print_summary(_summary(5, 1, None))
    out = capsys.readouterr().out
    assert out.count(" located ") == 5 and "more events" not in out
    assert "  1 encounter left out: coop run paper --json\n" in out
