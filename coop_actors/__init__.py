"""Creatures as processes: behaviours (pure), the budgeted loop, the process shell, the launcher and the CLI.

Importing this package is cheap on purpose: a creature process must start fast.
"""

__all__ = ["__version__"]

__version__ = "0.1.0"
