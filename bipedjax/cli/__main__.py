"""``python -m bipedjax.cli``: the same as the ``bipedjax`` console script."""

import sys

from bipedjax.cli import main

__all__: list[str] = []  # a script: nothing to import

sys.exit(main())
