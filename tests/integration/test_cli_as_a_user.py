"""`coop` as a new user runs it, as real processes: the whole story, where a router listens, one-line errors."""

from __future__ import annotations

import subprocess

import pytest
from fleet import COOP

pytestmark = pytest.mark.integration


def coop(*args: str) -> subprocess.CompletedProcess[str]:
    """`coop ARGS` to its end (subprocess.run waits for it, and kills it on a timeout)."""
    return subprocess.run([*COOP, *args], capture_output=True, text=True, timeout=120)


def test_run_tells_the_paper_story_to_its_end() -> None:
    done = coop("run", "paper", "--seed", "1", "--no-trace")
    assert done.returncode == 0, done.stderr[-2000:]
    story = done.stdout
    # The tow, both deliveries and the move: past the first dozen events, where the story used to stop.
    for line in ("r2 help_done object=Triangle4", "r3 task_done object=Cylinder1", "r1 task_done reason=move"):
        assert line in story, story
    assert "more events" not in story and "2 encounters left out: coop run paper --seed 1 --json\n" in story
    assert story.endswith("verdict: clean (exit code 0)\n")


def test_run_listening_on_an_address_says_where_and_a_task_not_done_exits_1() -> None:
    done = coop("run", "paper", "--listen", "127.0.0.2", "--no-trace", "--max-ticks", "5")
    assert "the router listens on tcp/127.0.0.2:" in done.stderr, done.stderr[-2000:]
    assert done.returncode == 1 and "verdict: failed (exit code 1)" in done.stdout


@pytest.mark.parametrize(
    ("args", "line"),
    [
        (("run", "--seed", "abc"), "coop run: --seed: 'abc' is not a whole number"),
        (("join", "garbage", "--name", "r1"), "coop join: ENDPOINT 'garbage' is not a Zenoh endpoint: "),
    ],
)
def test_a_mistyped_command_is_one_line_on_stderr_and_exits_2(args: tuple[str, ...], line: str) -> None:
    done = coop(*args)
    assert (done.returncode, done.stdout) == (2, "")
    assert done.stderr.startswith(line) and done.stderr.count("\n") == 1, done.stderr
