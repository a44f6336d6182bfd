"""Files of the runner: weights sources, strict JSON (non-finite floats as ``null``), atomic
writes, output folders and their lock (docs/CLI.md). Errors are ``ValueError`` subclasses whose
message starts with the parameter it concerns (``"out=/x: not writable (...)"``).
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import glob
import io
import json
import math
import os
import shutil
import socket
import tarfile
import tempfile
import time
from typing import Any, Callable, Iterator

import numpy as np

from bipedjax.errors import ParamError
from bipedjax.model import PAPER_WEIGHTS

__all__ = [
    "LOCK_NAME",
    "RESULTS_FORMATS",
    "OutDirError",
    "WeightsError",
    "as_float",
    "atomic_write_json",
    "atomic_write_text",
    "check_out_dir",
    "check_weights",
    "folder_archive",
    "jsonable",
    "load_weights",
    "locked",
    "read_json",
    "remove_leftovers",
    "staged_outputs",
    "unpack_folder",
]

#: The lock file of an output folder (:func:`locked`).
LOCK_NAME = ".bipedjax.lock"
#: The ``format`` values of the files :func:`load_weights` reads: train's and design's results
#: and evaluate's ``evaluate.json`` (a file without ``format``, e.g. written by hand, too).
RESULTS_FORMATS = (
    "bipedjax.results/1",
    "bipedjax.results/2",
    "bipedjax.results/3",
    "bipedjax.design/1",
    "bipedjax.design/2",
    "bipedjax.evaluate/1",
)


class WeightsError(ValueError):
    """A weights source that cannot be used (missing, wrong shape or type, non-finite)."""


class OutDirError(ParamError):
    """An output folder that cannot be created or written, or that another process writes:
    a :class:`~bipedjax.errors.ParamError` of ``out`` (``"out=DIR: reason"``)."""

    def __init__(self, path: Any, reason: str):
        path = os.fspath(path)
        super().__init__("out", path, reason, shown=str(path) if path.strip() else repr(path))


def _number_list(w: list, what: str) -> list:
    """A JSON list of numbers (``null`` -> NaN); booleans, strings and nesting refused."""
    for i, v in enumerate(w):
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            raise WeightsError(f"{what}: entry {i} is {v!r}, not a number")
    return [math.nan if v is None else v for v in w]


def check_weights(w: Any, dim: int | None = 76, what: str = "weights") -> np.ndarray:
    """``w`` as a finite ``(dim,)`` float32 array (a ``(1, dim)`` array is accepted; dim None:
    any length, which the caller checks against its config).

    Raises:
      WeightsError: not real numbers, the wrong shape, or NaN/inf entries (named by index).
    """
    if isinstance(w, list):
        w = _number_list(w, what)
    a = np.asarray(w)
    if a.dtype.kind not in "fiu":
        raise WeightsError(f"{what}: must be real numbers, got {a.dtype} values")
    a = a.astype(np.float64)
    if dim is None:
        dim = a.shape[-1] if a.ndim in (1, 2) else a.size
    if a.shape == (1, dim):
        a = a[0]
    if a.shape != (dim,):
        raise WeightsError(f"{what}: need {dim} numbers (shape ({dim},)), got shape {a.shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        raise WeightsError(
            f"{what}: {bad.size} non-finite value(s) (NaN or inf) at index "
            f"{', '.join(map(str, bad[:5]))}{' ...' if bad.size > 5 else ''}"
        )
    f32 = a.astype(np.float32)
    if not np.all(np.isfinite(f32)):
        raise WeightsError(f"{what}: values overflow float32")
    return f32


def _best_run(obj: dict, what: str) -> tuple[Any, dict]:
    """The weights of a results file's run of lowest E, and where they came from."""
    runs = obj.get("runs")
    if not isinstance(runs, list) or not runs:
        raise WeightsError(f"{what}: a results file needs a non-empty 'runs' list")
    values = []
    for r, run in enumerate(runs):
        if not isinstance(run, dict):
            raise WeightsError(
                f"{what}: runs[{r}] is {run!r}, not an object with "
                "'best_fitness' and 'best_weights'"
            )
        e = run.get("best_fitness")
        if e is not None and (isinstance(e, bool) or not isinstance(e, (int, float))):
            raise WeightsError(f"{what}: runs[{r}].best_fitness is {e!r}, not a number or null")
        values.append(as_float(e))
    # NaN (a hand-edited or foreign file: ours write null) never wins; +inf is last
    best = int(np.argmin([math.inf if math.isnan(v) else v for v in values]))
    run = runs[best]
    if "best_weights" not in run:
        raise WeightsError(f"{what}: runs[{best}] has no 'best_weights'")
    info = {"run": best, "seed": run.get("seed"), "best_fitness": run.get("best_fitness")}
    if "config" in obj:
        if not isinstance(obj["config"], dict):
            raise WeightsError(f"{what}: its 'config' is {obj['config']!r}, not an object")
        info["config"] = obj["config"]
    return run["best_weights"], info


def load_weights(source: Any, dim: int | None = 76) -> tuple[np.ndarray, dict]:
    """The (dim,) float32 weights of ``source`` and a description of where they came from.

    Args:
      source: ``"paper"`` (Table 5), an array, or a file: a ``results.json`` (its run of lowest
        E), a JSON object with ``best_weights`` or ``weights``, a JSON list, or a ``.npy``.
      dim: D, the number of weights (76 for q = 8); None: any length (see check_weights).

    Returns:
      ``(weights, info)``: info has ``source`` and, for a results file, ``run`` (0-based),
      ``seed``, ``best_fitness`` and ``config`` (unchecked).

    Raises:
      WeightsError: a missing or unreadable source, or no finite (dim,) real numbers in it.
    """
    if isinstance(source, str) and source.lower() == "paper":
        return check_weights(np.asarray(PAPER_WEIGHTS), dim, "paper"), {"source": "paper"}
    if not isinstance(source, (str, os.PathLike)):
        return check_weights(source, dim), {"source": "array"}
    path = os.fspath(source)
    what = f"weights file {path!r}"
    if not os.path.isfile(path):
        raise WeightsError(f"{path!r} is neither 'paper' nor an existing file")
    npy = path.endswith(".npy")
    if not npy and not path.endswith(".json"):
        raise WeightsError(f"{what}: use a .json (results or a list) or a .npy file, or 'paper'")
    try:
        w = np.load(path, allow_pickle=False) if npy else read_json(path)
    except (OSError, ValueError) as e:
        raise WeightsError(f"{what}: cannot read as {'.npy' if npy else 'JSON'} ({e})") from None
    info: dict[str, Any] = {"source": path}
    if npy:
        return check_weights(w.reshape(dim) if dim and w.size == dim else w, dim, what), info
    if isinstance(w, dict) and "format" in w and w["format"] not in RESULTS_FORMATS:
        raise WeightsError(
            f"{what}: its format {w['format']!r:.60} is not one this version "
            f"reads ({', '.join(RESULTS_FORMATS)})"
        )
    if isinstance(w, dict) and "runs" in w:
        w, extra = _best_run(w, what)
        info.update(extra)
    elif isinstance(w, dict):
        key = next((k for k in ("best_weights", "weights") if k in w), None)
        if key is None:
            raise WeightsError(f"{what}: needs a 'runs', 'best_weights' or 'weights' entry")
        w = w[key]
    if not isinstance(w, list):
        raise WeightsError(
            f"{what}: the weights are {type(w).__name__} {w!r:.40}, not a list of numbers"
        )
    return check_weights(w, dim, what), info


def as_float(v: Any) -> float:
    """A JSON number as float; ``null`` (how non-finite values are written) as ``+inf``."""
    return math.inf if v is None else float(v)


def jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars/arrays as Python values and non-finite floats as None."""
    if isinstance(obj, (np.ndarray, np.generic)):
        obj = obj.tolist()
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    return None if isinstance(obj, float) and not math.isfinite(obj) else obj


def read_json(path: str | os.PathLike) -> Any:
    """Read a JSON file written by :func:`atomic_write_json`."""
    with open(os.fspath(path), encoding="utf-8") as fh:
        return json.load(fh)


def _fsync_dir(directory: str) -> None:
    with contextlib.suppress(OSError):
        fd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)


@functools.lru_cache(maxsize=1)
def _default_mode() -> int:
    """0o666 less the umask: the mode ``open(path, "w")`` would give (mkstemp gives 0o600)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: str | os.PathLike, text: str) -> str:
    """Write ``text`` (UTF-8) to ``path`` atomically (via ``.<name>.<random>.tmp``, fsync'ed,
    ``os.replace``; an error, e.g. ENOSPC, leaves the old file); returns the absolute path."""
    path = os.path.abspath(os.fspath(path))
    directory, name = os.path.split(path)
    fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(text.encode("utf-8"))
            fh.flush()
            os.fchmod(fh.fileno(), _default_mode())
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise
    _fsync_dir(directory)
    return path


def atomic_write_json(path: str | os.PathLike, obj: Any) -> str:
    """Write ``jsonable(obj)`` to ``path`` atomically (strict JSON: no NaN/Infinity)."""
    return atomic_write_text(path, json.dumps(jsonable(obj), indent=1, allow_nan=False) + "\n")


def check_out_dir(path: str | os.PathLike) -> str:
    """Check, by a probe file (docs/CLI.md), that folder ``path`` is writable or can be made.

    Returns:
      The absolute path.

    Raises:
      OutDirError: ``"out=<path>: <reason>"``.
    """
    if not os.fspath(path).strip():
        raise OutDirError(
            path, "an empty folder name (give a folder, e.g. results/run1; '.' for the current one)"
        )
    path = os.path.abspath(os.fspath(path))
    probe = path
    while not os.path.exists(probe) and os.path.dirname(probe) != probe:
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        what = "is not a folder" if probe == path else f"cannot be made: {probe!r} is not a folder"
        raise OutDirError(path, what)
    try:
        fd, tmp = tempfile.mkstemp(dir=probe, prefix=".bipedjax-probe-")
        os.close(fd)
        os.unlink(tmp)
    except OSError as e:
        raise OutDirError(path, f"not writable ({e.strerror or e})") from None
    return path


def remove_leftovers(out_dir: str | os.PathLike) -> list[str]:
    """Delete what killed writers left in ``out_dir`` (staging folders, temporary files, write
    probes; docs/CLI.md), holding its lock (:func:`locked`); returns the removed paths."""
    d = glob.escape(os.path.abspath(os.fspath(out_dir)))
    removed = []
    for pattern in (".staging-*", ".*.tmp", "*.npz.*.tmp", ".bipedjax-probe-*"):
        for p in sorted(glob.glob(os.path.join(d, pattern))):
            with contextlib.suppress(FileNotFoundError):
                if os.path.isdir(p) and not os.path.islink(p):
                    shutil.rmtree(p)
                else:
                    os.unlink(p)
                removed.append(p)
    return removed


_HELD: set[str] = set()  # the lock paths this process holds


def _read_owner(fd: int) -> dict:
    try:
        owner = json.loads(os.pread(fd, 4096, 0))
    except (OSError, ValueError):
        return {}
    return owner if isinstance(owner, dict) else {}


def _owner_text(owner: dict) -> str:
    if not owner:
        return "another process"
    return f"process {owner.get('pid', '?')} on host {owner.get('host', '?')}"


@contextlib.contextmanager
def locked(out_dir: str | os.PathLike, *, log: Callable[[str], Any] | None = None) -> Iterator[str]:
    """Be the only writer of folder ``out_dir`` (made if missing) while the block runs: ``flock``
    on ``out_dir/.bipedjax.lock``, a dead owner's lock taken over (told to ``log``), then
    :func:`remove_leftovers`; re-entrant within a process (docs/CLI.md).

    Yields:
      The absolute path of the folder.

    Raises:
      OutDirError: ``"out=DIR: in use by process P ..."`` (a live owner).
    """
    say = log or (lambda s: None)
    out_dir = os.path.abspath(os.fspath(out_dir))
    path = os.path.join(out_dir, LOCK_NAME)
    if path in _HELD:
        yield out_dir
        return
    os.makedirs(out_dir, exist_ok=True)
    while True:
        try:  # never through a link: a symlinked lock would overwrite its target
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as e:
            if e.errno != errno.ELOOP:
                raise
            raise OutDirError(
                out_dir,
                f"its lock {path} is a symbolic link; remove it "
                "(bipedjax makes its own) or use another folder",
            ) from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            owner = _read_owner(fd)
            os.close(fd)
            if e.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            raise OutDirError(
                out_dir,
                f"in use by {_owner_text(owner)} (lock {path}); wait for it "
                "to finish or use another folder",
            ) from None
        with contextlib.suppress(FileNotFoundError):  # its previous owner may have removed it
            if os.fstat(fd).st_ino == os.stat(path).st_ino:
                break
        os.close(fd)
    try:
        owner = _read_owner(fd)
        if owner and owner.get("pid") != os.getpid():
            say(
                f"{out_dir}: took over the lock of {_owner_text(owner)}, which is no longer running"
            )
        me = {"pid": os.getpid(), "host": socket.gethostname(), "started": time.time()}
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(me).encode("utf-8"), 0)
        removed = remove_leftovers(out_dir)
        if removed:
            say(
                f"{out_dir}: removed {len(removed)} leftover(s) of an interrupted writer: "
                + ", ".join(os.path.basename(p) for p in removed[:4])
                + (" ..." if len(removed) > 4 else "")
            )
        _HELD.add(path)
        yield out_dir
    finally:
        _HELD.discard(path)
        with contextlib.suppress(FileNotFoundError):
            os.unlink(path)
        os.close(fd)


@contextlib.contextmanager
def staged_outputs(out_dir: str | os.PathLike) -> Iterator[str]:
    """Yield a hidden staging folder ``out_dir/.staging-XXXX``, removed at the end: on normal exit
    its files are first moved into ``out_dir`` (``os.replace``, atomic per file); on an exception
    ``out_dir`` keeps its previous files."""
    out_dir = os.path.abspath(os.fspath(out_dir))
    os.makedirs(out_dir, exist_ok=True)
    stage = tempfile.mkdtemp(dir=out_dir, prefix=".staging-")
    try:
        yield stage
        for root, _, files in os.walk(stage):
            target = os.path.normpath(os.path.join(out_dir, os.path.relpath(root, stage)))
            os.makedirs(target, exist_ok=True)
            for name in files:
                src = os.path.join(root, name)
                with open(src, "rb+") as fh:
                    os.fsync(fh.fileno())
                os.replace(src, os.path.join(target, name))
        _fsync_dir(out_dir)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def folder_archive(path: str | os.PathLike) -> bytes:
    """Folder ``path`` as an uncompressed tar in memory: its files, folders and links, not its
    lock; ``b""`` where there is no folder (what :func:`unpack_folder` makes again)."""
    path = os.fspath(path)
    if not os.path.isdir(path):
        return b""
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w") as tar:
        tar.add(path, arcname=".", filter=lambda t: None if t.name == f"./{LOCK_NAME}" else t)
    return buf.getvalue()


def unpack_folder(data: bytes, path: str | os.PathLike) -> None:
    """Make folder ``path`` from :func:`folder_archive`'s ``data`` (``b""``: nothing made)."""
    if data:
        with tarfile.open(fileobj=io.BytesIO(data)) as tar:
            safe = {"filter": "tar"} if hasattr(tarfile, "tar_filter") else {}  # 3.11.4+
            tar.extractall(os.fspath(path), **safe)
