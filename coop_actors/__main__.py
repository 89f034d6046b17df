"""``python -m coop_actors`` is the ``coop`` command."""

import sys

from coop_actors import CHILD_ROLES

if len(sys.argv) > 1 and sys.argv[1] in CHILD_ROLES:
    # Child processes write JSON logs and never draw on a terminal; without this, importing structlog
    # imports rich for its console renderer: ~90 ms more start-up for every process of a fleet.
    sys.modules["rich"] = None  # type: ignore[assignment]

# Only now: the CLI imports structlog, and structlog imports rich unless the line above ran first.
from coop_actors.cli import main

raise SystemExit(main())
