"""``python -m boatbench`` is the ``boatbench`` command."""

from boatbench.cli import main

raise SystemExit(main())
