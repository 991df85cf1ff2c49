"""``python -m flapopt.cli``: the same as the ``flapopt`` command."""

from flapopt.cli import main

raise SystemExit(main())
