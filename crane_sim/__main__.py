"""``python -m crane_sim``: the same as the ``crane-sim`` command."""

from crane_sim.cli import main

raise SystemExit(main())
