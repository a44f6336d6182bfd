"""``python -m bipedjax.cli``: the same as the ``bipedjax`` console script."""

import sys

from bipedjax.cli import main

sys.exit(main())
