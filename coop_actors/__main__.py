"""``python -m coop_actors`` is the ``coop`` command."""

import sys

# The same list as cli.CHILD_ROLES, spelled out: importing cli first would import structlog, then rich.
if len(sys.argv) > 1 and sys.argv[1] in ("creature", "world-service", "router", "record", "fork-server"):
    # Child processes write JSON logs and never draw on a terminal; without this, importing structlog
    # imports rich for its console renderer: ~90 ms more start-up for every process of a fleet.
    sys.modules["rich"] = None  # type: ignore[assignment]

from coop_actors.cli import main

raise SystemExit(main())
