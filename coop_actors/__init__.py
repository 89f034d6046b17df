"""Creatures as processes: behaviours (pure), the budgeted loop, the process shell, the launcher and the CLI.

Importing this package is cheap on purpose (it re-exports nothing): a creature process must start fast.
"""

__all__ = ["CHILD_ROLES", "__version__"]

__version__ = "0.1.0"

# The roles the launcher starts: they log JSON lines to stderr and never draw on a terminal. Here, not in
# the CLI, so that ``python -m coop_actors`` can tell a child before it imports anything.
CHILD_ROLES = ("creature", "world-service", "router", "record", "fork-server")
