# `make run` installs and runs the paper scenario; `make test` installs and runs the suite.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-fast lint bench clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/coop run paper --seed 1

# Two workers, tests spread one by one, but a file marked xdist_group whole on one; the 20 slowest are listed.
test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/pytest -q -n 2 --dist loadgroup --durations=20

# The unit tests alone, for the inner loop: no real processes (tests/integration and every test marked
# integration) and none of the in-process grids; `make test` runs all of them.
test-fast: $(STAMP)
	$(BIN)/pytest -q -n 2 --dist loadgroup -m "not grid and not integration" tests/protocol tests/world_service tests/coop_actors tests/test_architecture.py tests/test_fidelity.py

bench: $(STAMP)
	$(BIN)/coop bench fleet

clean:
	rm -rf $(VENV) build *.egg-info
