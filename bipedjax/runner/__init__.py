"""The runner: training calls, their files and their checks, knowing nothing of the command line.

:mod:`~bipedjax.runner.loop` (:func:`run`: R runs of an optimizer as one resumable job),
:mod:`~bipedjax.runner.distributed` (several processes),
:mod:`~bipedjax.runner.training` (the training calls), :mod:`~bipedjax.runner.job` (the gate of
every resumable job: the lock, fresh or resume, overwrite), :mod:`~bipedjax.runner.files`
(weights, JSON, atomic writes, the lock), :mod:`~bipedjax.runner.config_file`,
:mod:`~bipedjax.runner.fingerprint`, :mod:`~bipedjax.runner.machine` (docs/CLI.md). Errors are
``ValueError`` whose message starts with the parameter (``"pop_size=4: ..."``), or ``OSError``
for the environment (a full disk).
"""

from bipedjax.runner import distributed
from bipedjax.runner.config_file import load_config, load_robot
from bipedjax.runner.files import OutDirError, WeightsError, check_out_dir, load_weights, locked
from bipedjax.runner.loop import run
from bipedjax.runner.machine import machine_info
from bipedjax.runner.training import (
    ALGO_NAMES,
    DEFAULT_POLISH_STEPS,
    LOWER,
    UPPER,
    TrainSpec,
    check_params,
    check_resume,
    make_spec,
    summarize,
    train,
)

__all__ = [
    "ALGO_NAMES",
    "DEFAULT_POLISH_STEPS",
    "LOWER",
    "OutDirError",
    "TrainSpec",
    "UPPER",
    "WeightsError",
    "check_out_dir",
    "check_params",
    "check_resume",
    "distributed",
    "load_config",
    "load_robot",
    "load_weights",
    "locked",
    "machine_info",
    "make_spec",
    "run",
    "summarize",
    "train",
]
