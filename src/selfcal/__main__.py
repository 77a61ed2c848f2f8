"""``python -m selfcal`` is the ``selfcal`` command."""

from .cli import main

raise SystemExit(main())
