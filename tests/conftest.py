"""Shared fixtures: small, stable weight vectors for cross-implementation tests.

The suite runs under the XLA flags the command line sets (``configure_cpu``, one device):
the configuration whose results ``make run`` reports. ``test_fitness`` checks in a
separate process that the flags change no bit of an "fd" result.
"""

import atexit
import os
import shutil
import tempfile

# The command line turns on JAX's persistent compilation cache: every test (and every
# process a test starts, which inherits the environment) uses a temporary one.
_CACHE = tempfile.mkdtemp(prefix="bipedjax-test-cache-")
os.environ.setdefault("BIPEDJAX_CACHE_DIR", _CACHE)
atexit.register(shutil.rmtree, _CACHE, True)

from bipedjax.xla_setup import configure_cpu  # noqa: E402

configure_cpu(devices=1)  # before JAX starts its backend

import numpy as np  # noqa: E402
import pytest  # noqa: E402

import bipedjax as bj  # noqa: E402
from bipedjax.model.narx import layout  # noqa: E402


def stable_weights(n: int, seed: int = 0, scale: float = 2.0) -> np.ndarray:
    """(n, 76) weights whose closed loop is stable in "fd" mode.

    The two real-ZMP inputs get zero weights (rows 0 and 1 of V, MODEL.md §4), and the
    rest are small, so the parameters vary smoothly with the reference alone.
    """
    rng = np.random.default_rng(seed)
    w = rng.uniform(-scale, scale, (n, 76)).astype(np.float32)
    w[:, layout(8).feedback] = 0.0
    return w


@pytest.fixture
def config_fd():
    return bj.Config(accel="fd")


@pytest.fixture
def config_ad():
    return bj.Config(accel="ad")
