"""The ground-truth checkers on the mutation grid: the unmodified co-op flags none, each planted bug its own.

`python benchmarks/mutation_score.py` prints the same as a table with the score.
"""

from __future__ import annotations

import logging

import pytest
import structlog
from mutants import MUTANTS, Mutant
from mutation_score import GRID, MAP_GRID, SCENARIOS, flags, grid, hunt, map_grid

from coop_actors.audit import CHECKERS

pytestmark = pytest.mark.grid  # the mutation grid and the recorded digests: make test, not test-fast


@pytest.fixture(autouse=True)
def _quiet() -> None:
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))


def test_the_grid_has_at_most_100_runs_and_every_mutant_names_a_real_checker() -> None:
    assert GRID <= 100 and MAP_GRID <= 40
    names = {c.name for c in CHECKERS}
    assert {m.checker for m in MUTANTS} <= names
    assert len(MUTANTS) >= 12


def test_the_grid_is_the_union_of_its_scenarios_runs() -> None:
    labels = [label for label, _seed, _sc in grid()]
    assert len(labels) == GRID and all(label.split(" seed ")[0] in SCENARIOS for label in labels)


# One test a scenario, so that the two workers of `make test` share the grid instead of one running it alone.
@pytest.mark.parametrize("scenario", SCENARIOS)
def test_the_unmodified_code_is_flagged_by_no_checker_on_the_whole_grid(scenario: str) -> None:
    runs = [(label, seed, sc) for label, seed, sc in grid() if label.split(" seed ")[0] == scenario]
    flagged = {label: f for label, seed, sc in runs if (f := flags(sc, seed))}
    assert runs and flagged == {}


def test_the_unmodified_space_maps_are_flagged_by_no_checker_on_the_map_grid() -> None:
    flagged = {label: f for label, seed, sc in map_grid() if (f := flags(sc, seed))}
    assert flagged == {}


def test_at_least_four_planted_bugs_are_in_the_space_maps_code() -> None:
    assert len([m for m in MUTANTS if m.grid == "maps"]) >= 4


@pytest.mark.parametrize("mutant", MUTANTS, ids=lambda m: m.name)
def test_a_planted_bug_is_caught_by_the_checker_it_was_planted_for(mutant: Mutant) -> None:
    row = hunt(mutant)
    assert row.caught, f"{mutant.name} ({mutant.why}) was flagged only by {row.caught_by} in {row.runs} runs"
