"""Several processes, one batch of runs: ``jax.distributed`` and a global ``("runs",)`` mesh.

JAX's multi-controller runtime joins P processes into one set of devices; the driver
(:func:`bipedjax.optimizers.run`) spreads the runs axis over the global mesh as over one
process's devices, so results are bit-identical to one process whenever the objective is
batch-invariant. Either every process calls ``run`` with the same arguments (SPMD), or process
0 runs the command inside :func:`lead` and the others :func:`serve` its forwarded driver calls
(docs/OPTIMIZERS.md). Messages go through the coordination service's key-value store, bulk
data (a checkpoint) over the collectives (gloo on CPU). :func:`initialize` must run before
anything touches the JAX backend.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import os
import pickle
import socket
import sys
import threading
from typing import Any, Callable, Iterator, Mapping

import numpy as np

from bipedjax.errors import ParamError

__all__ = [
    "HEARTBEAT_TIMEOUT_S",
    "JOIN_TIMEOUT_S",
    "Cluster",
    "check_port",
    "cluster_from_env",
    "gloo_available",
    "join_timeout_s",
    "initialize",
    "is_main",
    "lead",
    "multiprocess",
    "process_index",
    "resolve",
    "serve",
    "share_bytes",
    "share_json",
]

#: The variables JAX's ``SlurmCluster`` reads (all must be set; srun sets them in a job step).
SLURM_VARS = (
    "SLURM_JOB_ID",
    "SLURM_STEP_NODELIST",
    "SLURM_NTASKS",
    "SLURM_PROCID",
    "SLURM_LOCALID",
)
_PREFIX = "bipedjax/msg/"
_seq = itertools.count()  # message numbers: every process sends/receives in the same order
_leading = False


class Cluster(dict):
    """Arguments of ``jax.distributed.initialize`` (empty: JAX detects SLURM by itself)."""


def gloo_available() -> bool:
    """Whether the installed jaxlib has the gloo CPU collectives (needed on CPU)."""
    try:
        from jax._src.lib import _jax
    except ImportError:  # older jaxlib
        try:
            from jax._src.lib import xla_client

            _jax = xla_client._xla
        except ImportError:
            return False
    return hasattr(_jax, "make_gloo_tcp_collectives")


def cluster_from_env(environ: Mapping[str, str] | None = None) -> Cluster | None:
    """A :class:`Cluster` where SLURM started several tasks (``SLURM_NTASKS`` > 1), else None.

    Only inside a job step (``srun``), where all of :data:`SLURM_VARS` are set: a plain
    ``sbatch`` script's shell is one process and stays one.
    """
    env = os.environ if environ is None else environ
    if (
        all(v in env for v in SLURM_VARS)
        and env["SLURM_NTASKS"].isdigit()
        and int(env["SLURM_NTASKS"]) > 1
    ):
        return Cluster()
    return None


def resolve(
    coordinator: str | None,
    num_processes: int | None,
    process_id: int | None,
    environ: Mapping[str, str] | None = None,
) -> Cluster | None:
    """The cluster to join from explicit settings, else from SLURM's variables; None: one process.

    Raises:
      ValueError: ``"<name>=<value>: <reason>"`` (a setting missing or out of range).
    """
    given = {"coordinator": coordinator, "num_processes": num_processes, "process_id": process_id}
    if all(v is None for v in given.values()):
        return cluster_from_env(environ)
    missing = [k for k, v in given.items() if v is None]
    if missing:
        k = missing[0]
        raise ParamError(
            k,
            None,
            "coordinator, num_processes and process_id go together "
            f"(missing: {', '.join(missing)})",
        )
    host, _, port = str(coordinator).rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ParamError("coordinator", coordinator, "must be HOST:PORT with a port in [1, 65535]")
    for k in ("num_processes", "process_id"):
        v = given[k]
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)):
            raise ParamError(k, v, "must be an integer")
    if num_processes < 1:
        raise ParamError("num_processes", num_processes, "must be >= 1")
    if not 0 <= process_id < num_processes:
        raise ParamError(
            "process_id",
            process_id,
            f"must lie in [0, {num_processes - 1}] (num_processes = {num_processes})",
        )
    if num_processes == 1:
        return None
    return Cluster(
        coordinator_address=str(coordinator),
        num_processes=int(num_processes),
        process_id=int(process_id),
    )


#: Seconds every process waits for all P to join before it ends with one line and status 1
#: (a missing peer, two with one --process-id); the variable BIPEDJAX_JOIN_TIMEOUT_S overrides.
JOIN_TIMEOUT_S = 60
#: Seconds without a peer's heartbeat after which the runtime gives the job up (JAX: 100).
HEARTBEAT_TIMEOUT_S = 30


def check_port(address: str) -> None:
    """Refuse a coordinator port that is in use on this host (JAX's service would crash on it).

    Raises:
      RuntimeError: ``"coordinator=HOST:PORT: port PORT is in use on this host; ..."``.
    """
    port = int(address.rpartition(":")[2])
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # TIME_WAIT is no owner
        try:
            s.bind(("", port))
        except OSError as e:
            raise RuntimeError(
                f"coordinator={address}: port {port} is in use on this host "
                f"({e.strerror or e}); give another free port"
            ) from None


def join_timeout_s() -> int:
    """:data:`JOIN_TIMEOUT_S`, or the integer in BIPEDJAX_JOIN_TIMEOUT_S (>= 1)."""
    text = os.environ.get("BIPEDJAX_JOIN_TIMEOUT_S", "")
    return max(int(text), 1) if text.strip().isdigit() else JOIN_TIMEOUT_S


def initialize(
    cluster: Cluster | None, *, timeout_s: int | None = None, prog: str = "bipedjax"
) -> bool:
    """Join ``cluster`` (None: stay one process); returns whether several processes run.

    Turns on gloo for the CPU collectives (ignored by GPU backends), checks that process 0's
    coordinator port is free, then calls ``jax.distributed.initialize``. Where the processes do
    not all join within ``timeout_s`` (None: :func:`join_timeout_s`), a watchdog prints one
    line ``"<prog>: error: ..."`` and ends the process with status 1, before JAX's own timeout
    (which aborts). Must run before anything touches the JAX backend.

    Raises:
      RuntimeError: the jaxlib has no gloo (CPU clusters need it), the port is in use, or the
        runtime refused to join (one line).
    """
    if cluster is None:
        return False
    import jax

    if not gloo_available():
        raise RuntimeError(
            "this jaxlib has no gloo CPU collectives; multi-process runs need "
            "a jaxlib built with them (pip install -U jaxlib)"
        )
    timeout = join_timeout_s() if timeout_s is None else int(timeout_s)
    address = cluster.get("coordinator_address")
    if address is not None and cluster.get("process_id") == 0:
        check_port(address)
    jax.config.update("jax_cpu_collectives_implementation", "gloo")
    joined = threading.Event()

    def watchdog() -> None:
        if not joined.wait(timeout):
            n = cluster.get("num_processes", "all")
            print(
                f"{prog}: error: the {n} processes did not all join"
                + (f" at {address}" if address else "")
                + f" within {timeout} s (a process "
                "missing or not started, or two with the same --process-id; "
                "BIPEDJAX_JOIN_TIMEOUT_S sets the wait)",
                file=sys.stderr,
                flush=True,
            )
            os._exit(1)

    threading.Thread(target=watchdog, name="bipedjax-join", daemon=True).start()
    try:
        jax.distributed.initialize(
            **cluster,
            initialization_timeout=timeout + 30,
            heartbeat_timeout_seconds=HEARTBEAT_TIMEOUT_S,
        )
    except Exception as e:  # noqa: BLE001 - the runtime's error, as one line
        text = (str(e).strip().splitlines() or [type(e).__name__])[0][:300]
        raise RuntimeError(f"joining the processes failed: {text}") from None
    finally:
        joined.set()
    return jax.process_count() > 1


def process_index() -> int:
    """``jax.process_index()`` (starts the backend)."""
    import jax

    return jax.process_index()


def multiprocess() -> bool:
    """Whether this program is one of several JAX processes (starts the backend)."""
    import jax

    return jax.process_count() > 1


def is_main() -> bool:
    """Whether this process writes the files (process 0, or the only one)."""
    return not multiprocess() or process_index() == 0


def _client():
    from jax._src import distributed

    return distributed.global_state.client


def _post(value: bytes) -> None:
    _client().key_value_set_bytes(f"{_PREFIX}{next(_seq)}", value)


def _wait(poll_ms: int = 60_000) -> bytes:
    key = f"{_PREFIX}{next(_seq)}"
    while True:
        try:
            return _client().blocking_key_value_get_bytes(key, poll_ms)
        except Exception as err:  # noqa: BLE001 - a timeout: wait on; anything else: raise
            if "DEADLINE" not in str(err).upper():
                raise


def share_json(value: Any = None) -> Any:
    """Process 0's JSON-able ``value``, on every process (one process: ``value``)."""
    if not multiprocess():
        return value
    if process_index() == 0:
        _post(json.dumps(value).encode())
        return value
    return json.loads(_wait().decode())


def share_bytes(data: bytes | None = None) -> bytes:
    """Process 0's ``data`` on every process, broadcast over the collectives (bulk data)."""
    if not multiprocess():
        return data or b""
    from jax.experimental import multihost_utils

    main = process_index() == 0
    n = share_json(len(data or b"") if main else None)
    if n == 0:
        return b""
    buf = np.frombuffer(data, np.uint8) if main else np.zeros(n, np.uint8)
    return np.asarray(multihost_utils.broadcast_one_to_all(buf)).tobytes()  # uint8 sums: exact


def gather(tree):
    """Every process's shards of global arrays, as whole host (NumPy) arrays."""
    import jax

    if not multiprocess():
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)


# --- lead / serve -----------------------------------------------------------------------------
def forward(func: Callable, kwargs: dict) -> None:
    """Process 0 inside :func:`lead`: have every other process call ``func(**kwargs)`` too."""
    if _leading:
        _post(pickle.dumps(("call", func, kwargs)))


@contextlib.contextmanager
def lead() -> Iterator[Callable[[int], None]]:
    """Process 0 runs a command; the others :func:`serve` its driver calls until it ends.

    Yields a function to record the exit status the other processes return with (default 1
    when the block raises, else 0); it is sent to them when the block ends.
    """
    global _leading
    status = [0]
    _leading = multiprocess() and process_index() == 0
    try:
        yield lambda s: status.__setitem__(0, int(s))
    except BaseException:
        status[0] = status[0] or 1
        raise
    finally:
        if _leading:
            _leading = False
            _post(pickle.dumps(("stop", status[0], None)))


def serve(log: Callable[[str], Any] | None = None) -> int:
    """A process other than 0: run process 0's forwarded calls until it stops; its status.

    A call that raises here is reported to ``log`` and the next one awaited (process 0 meets
    the same error, since every process computes from the same data).
    """
    say = log or (lambda s: print(s, file=sys.stderr, flush=True))
    while True:
        kind, func, kwargs = pickle.loads(_wait())
        if kind == "stop":
            return func
        try:
            func(**kwargs)
        except Exception as err:  # noqa: BLE001 - process 0 reports it
            text = str(err).splitlines()[0][:300] if str(err) else ""
            say(f"process {process_index()}: {type(err).__name__}: {text}")
