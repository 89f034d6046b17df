"""Plants one bug (benchmarks/mutants.py) in every process of a fleet, for checking mutants in real fleets.

A fleet started with ``PYTHONPATH=benchmarks/mutant_site:benchmarks`` and ``COOP_MUTANT=<name>`` in its
environment runs the mutated function in the launcher, the fork server and so every child it forks
(or, with ``--spawn exec``, in each child's own interpreter). Without COOP_MUTANT it does nothing.
"""

from __future__ import annotations

import os

_name = os.environ.get("COOP_MUTANT")
if _name:
    from mutants import MUTANTS

    [_mutant] = [m for m in MUTANTS if m.name == _name]
    # Kept for the life of the process: a collected context would close and restore the original.
    _applied = _mutant.applied()
    _applied.__enter__()
