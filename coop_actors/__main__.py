"""``python -m coop_actors`` is the ``coop`` command."""

from coop_actors.cli import main

raise SystemExit(main())
