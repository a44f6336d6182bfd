"""The ``bipedjax`` command line (console script ``bipedjax = "bipedjax.cli:main"``).

:mod:`bipedjax.cli.app` (argparse, the commands, exit statuses),
:mod:`bipedjax.cli.errors` (flag-named errors), :mod:`bipedjax.cli.progress` (the progress
line). Nothing in the library imports this package. Importing it does not import JAX:
:func:`main` does, so that a Ctrl-C during that import exits with status 130 too.
"""

import importlib
import os
import signal
import sys

__all__ = ["build_parser", "main"]


def main(argv=None) -> int:
    """Run ``bipedjax`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    if argv is None:  # the console script: a Ctrl-C before the commands start ends it at once
        signal.signal(signal.SIGINT, _interrupted_at_start)  # (app.main installs its own)
    app = importlib.import_module("bipedjax.cli.app")
    return app.main(argv)


def _interrupted_at_start(signum, frame):
    # while JAX is imported nothing has been written; a KeyboardInterrupt raised there can be
    # swallowed (in a gc callback) or crash the interpreter's shutdown, so leave at once
    print("bipedjax: interrupted", file=sys.stderr, flush=True)
    os._exit(130)


def __getattr__(name: str):
    if name == "build_parser":
        return importlib.import_module("bipedjax.cli.app").build_parser
    raise AttributeError(f"module 'bipedjax.cli' has no attribute {name!r}")
