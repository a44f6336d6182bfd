"""``python -m bipedjax``: the same command line as the ``bipedjax`` console script."""

import sys

from bipedjax.cli import main

__all__: list[str] = []  # a script: nothing to import

if __name__ == "__main__":
    sys.exit(main())
