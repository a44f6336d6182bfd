"""The ``bipedjax`` command line (console script ``bipedjax = "bipedjax.cli:main"``).

:mod:`bipedjax.cli.app` (argparse, the commands, exit statuses),
:mod:`bipedjax.cli.errors` (flag-named errors), :mod:`bipedjax.cli.progress` (the progress
line). Nothing in the library imports this package. Importing it does not import JAX:
:func:`main` does, so that a Ctrl-C during that import exits with status 130 too.
"""

import os
import signal
import sys

__all__ = ["main"]


def main(argv=None) -> int:
    """Run ``bipedjax`` with ``argv`` (default ``sys.argv[1:]``); returns the exit status."""
    args = sys.argv[1:] if argv is None else list(argv)
    if args in (["--version"], ["-V"]):  # answered without importing JAX
        from bipedjax import __version__

        print(f"bipedjax {__version__}")
        return 0
    if argv is None:  # the console script: a Ctrl-C before the commands start ends it at once
        signal.signal(signal.SIGINT, _interrupted_at_start)  # (app.main installs its own)
    from bipedjax.cli import app  # imports JAX

    return app.main(argv)


def _interrupted_at_start(signum, frame):
    # while JAX is imported nothing has been written; a KeyboardInterrupt raised there can be
    # swallowed (in a gc callback) or crash the interpreter's shutdown, so leave at once
    print("bipedjax: interrupted", file=sys.stderr, flush=True)
    os._exit(130)
