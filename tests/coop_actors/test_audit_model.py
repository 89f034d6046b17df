"""The audit's own limits: taken from the paper and the fault model, so a drift of the brain's is caught."""

from __future__ import annotations

import ast
import logging
from pathlib import Path

import msgspec
import pytest
import structlog
from mutants import MUTANTS, Mutant
from mutation_score import flags

from coop_actors.audit import CHECKERS, model
from coop_actors.behaviours import tunables
from coop_actors.scenarios import resolve_scenario

AUDIT = Path(model.__file__).parent
# The brain's constants the audit keeps limits of its own for (a handover constant's drift has its own grid).
DRIFTS = [
    m for m in MUTANTS if m.where.startswith("coop_actors.behaviours.tunables:") and m.checker in ("locate", "tasks")
]


@pytest.fixture(autouse=True)
def _quiet() -> None:
    structlog.configure(wrapper_class=structlog.make_filtering_bound_logger(logging.ERROR))


def test_no_module_of_the_audit_imports_the_brain() -> None:
    imported = {
        (path.name, node.module)
        for path in AUDIT.glob("*.py")
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8")))
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("coop_actors.behaviours")
    }
    assert imported == set()


def test_the_locate_and_tasks_checkers_run_with_the_audits_own_limits() -> None:
    params = {c.name: getattr(c.run, "keywords", {}) for c in CHECKERS}
    assert params["locate"] == {"hop_timeout": model.HOP_TIMEOUT} and model.HOP_TIMEOUT == 11
    assert params["tasks"] == {"retrieve_speed": model.RETRIEVE_SPEED} and model.RETRIEVE_SPEED == 5.0


def test_the_brains_hop_timeout_and_retrieve_speed_are_within_the_audits() -> None:
    assert tunables.HOP_TIMEOUT >= model.HOP_TIMEOUT  # a hop is given at least the time a fair one may take
    assert tunables.RETRIEVE_SPEED <= model.RETRIEVE_SPEED  # done no farther than a normal step from home


@pytest.mark.parametrize("mutant", DRIFTS, ids=lambda m: m.name)
def test_a_drift_of_the_brains_constant_is_caught_by_its_checker_on_a_small_grid(mutant: Mutant) -> None:
    # A done short of home needs a last step that ends short (the way home blocked, a slip), so the grid has
    # moved-target beside paper: its retrievers come home past what the operator moved.
    grid = []
    for name in ("paper", "moved-target"):
        base = resolve_scenario(name)
        faulty = msgspec.structs.replace(base.faults, loss=0.3, latency=(1, 3), dup=0.2)
        grid += [(sc, seed) for sc in (base, msgspec.structs.replace(base, faults=faulty)) for seed in (1, 2)]
    assert not any(flags(sc, seed) for sc, seed in grid)
    with mutant.applied():
        caught = [(sc.name, seed) for sc, seed in grid if mutant.checker in flags(sc, seed)]
    assert caught, f"{mutant.name} went unflagged on paper and moved-target seeds 1..2, with and without RF faults"
