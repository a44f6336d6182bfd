"""``python -m bipedjax``: the same command line as the ``bipedjax`` console script."""

import sys

from bipedjax.cli import main

if __name__ == "__main__":
    sys.exit(main())
