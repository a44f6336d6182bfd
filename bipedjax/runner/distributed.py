"""Several processes, one batch of runs: ``jax.distributed`` and a global ``("runs",)`` mesh.

JAX's multi-controller runtime joins P processes into one set of devices; the driver
(:func:`bipedjax.runner.run`) spreads the runs axis over the global mesh as over one
process's devices, so results are bit-identical to one process whenever the objective is
batch-invariant. Every process runs the same program (SPMD): the same driver calls with the
same arguments, in the same order. Process 0's decisions (a stop, a checkpoint read on resume)
reach the others by :func:`share_json` and :func:`share_bytes`, broadcasts over the collectives
(gloo on CPU), the only channel between processes (docs/SCALING.md). :func:`initialize` must
run before anything touches the JAX backend.
"""

from __future__ import annotations

import json
import os
import socket
import sys
import threading
from typing import Any, Mapping

import numpy as np

from bipedjax.errors import ParamError

__all__ = [
    "HEARTBEAT_TIMEOUT_S",
    "JOIN_TIMEOUT_S",
    "Cluster",
    "PeerError",
    "agree",
    "check_port",
    "cluster_from_env",
    "differing",
    "gather",
    "gloo_available",
    "join_timeout_s",
    "initialize",
    "leave",
    "peer_gone",
    "peer_line",
    "is_main",
    "multiprocess",
    "process_index",
    "resolve",
    "share_bytes",
    "share_json",
    "zero_failed",
]

#: The variables JAX's ``SlurmCluster`` reads (all must be set; srun sets them in a job step).
SLURM_VARS = (
    "SLURM_JOB_ID",
    "SLURM_STEP_NODELIST",
    "SLURM_NTASKS",
    "SLURM_PROCID",
    "SLURM_LOCALID",
)


class Cluster(dict):
    """Arguments of ``jax.distributed.initialize`` (empty: JAX detects SLURM by itself)."""


def gloo_available() -> bool:
    """Whether this JAX offers the gloo CPU collectives (multi-process runs on CPU need them).

    A jaxlib built without them fails when the backend starts; :func:`initialize` reports that
    as one line.
    """
    import jax

    return sys.platform != "win32" and "jax_cpu_collectives_implementation" in jax.config.values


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


_JOINED = [False]  # initialize() joined a cluster (leave() before os._exit)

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
        n = jax.process_count()  # starts the backend: its failure (no gloo) as one line too
    except Exception as e:  # noqa: BLE001 - the runtime's error, as one line
        text = (str(e).strip().splitlines() or [type(e).__name__])[0][:300]
        raise RuntimeError(f"joining the processes failed: {text}") from None
    finally:
        joined.set()
    _JOINED[0] = True
    return n > 1


#: Words of the runtime's errors when a peer is gone (gloo's socket, the coordination service).
_PEER_GONE = ("Gloo", "Connection reset", "heartbeat", "coordination service")


def peer_line(reason: str) -> str:
    """The one line of a process whose peer ended, with the runtime's ``reason``."""
    return f"another process of this command ended or cannot be reached ({reason[:200]})"


def peer_gone(err: BaseException) -> str | None:
    """One line for an error of a collective whose peer ended, else None (one process: None)."""
    text = (str(err).strip().splitlines() or [""])[0]
    if not _JOINED[0] or not any(w in text for w in _PEER_GONE):
        return None
    return peer_line(text)


def leave() -> None:
    """Leave the processes (``jax.distributed.shutdown``, a barrier) if :func:`initialize`
    joined them: before ``os._exit``, which skips the exit hook that does it (a peer whose
    coordinator vanishes without it is aborted by the runtime)."""
    if _JOINED[0]:
        import jax

        _JOINED[0] = False
        jax.distributed.shutdown()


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


def share_bytes(data: bytes | None = None) -> bytes:
    """Process 0's ``data`` on every process (one process: ``data``), over the collectives.

    Every process must call it at the same point of the same program (SPMD); the others'
    ``data`` is ignored.
    """
    if not multiprocess():
        return data or b""
    from jax.experimental import multihost_utils

    main = process_index() == 0
    size = np.array([len(data or b"") if main else 0], np.int64)
    n = int(np.asarray(multihost_utils.broadcast_one_to_all(size))[0])
    if n == 0:
        return b""
    buf = np.frombuffer(data, np.uint8) if main else np.zeros(n, np.uint8)
    return np.asarray(multihost_utils.broadcast_one_to_all(buf)).tobytes()  # uint8 sums: exact


def share_json(value: Any = None) -> Any:
    """Process 0's JSON-able ``value`` on every process (one process: ``value``)."""
    if not multiprocess():
        return value
    text = json.dumps(value).encode() if process_index() == 0 else None
    return json.loads(share_bytes(text).decode())


class PeerError(RuntimeError):
    """Other processes of the command could not go on (their own lines say why)."""

    def __init__(self, failed: list[int]):
        self.failed = failed
        super().__init__(
            f"process(es) {', '.join(map(str, failed))} could not start the job "
            "(their own error lines say why)"
        )


_ZERO_FAILED = [False]  # process 0 failed at an agree(): it reports it for all


def agree(ok: bool) -> list[int]:
    """The processes whose ``ok`` is False (one process: ``[]`` or ``[0]``), on every process."""
    if not multiprocess():
        return [] if ok else [0]
    from jax.experimental import multihost_utils

    flags = np.asarray(multihost_utils.process_allgather(np.array([not ok], np.int32)))
    failed = [int(i) for i in np.flatnonzero(flags.reshape(-1))]
    _ZERO_FAILED[0] = _ZERO_FAILED[0] or 0 in failed
    return failed


def zero_failed() -> bool:
    """Whether process 0 failed at an :func:`agree` (its error line speaks for every process)."""
    return _ZERO_FAILED[0]


def differing(value: Any) -> tuple[list[int], Any]:
    """The processes whose JSON-able ``value`` is not process 0's (one process: none), and
    process 0's value, on every process."""
    if not multiprocess():
        return [], value
    zero = share_json(value)
    return agree(json.dumps(value, sort_keys=True) == json.dumps(zero, sort_keys=True)), zero


def gather(tree):
    """Every process's shards of global arrays, as whole host (NumPy) arrays."""
    import jax

    if not multiprocess():
        return jax.device_get(tree)
    from jax.experimental import multihost_utils

    return multihost_utils.process_allgather(tree, tiled=True)
