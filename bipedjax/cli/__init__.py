"""The ``bipedjax`` command line (console script ``bipedjax = "bipedjax.cli:main"``).

:mod:`bipedjax.cli.main` (argparse, the four commands, exit statuses),
:mod:`bipedjax.cli.errors` (flag-named errors), :mod:`bipedjax.cli.progress` (the progress
line). Nothing in the library imports this package.
"""

from bipedjax.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
