"""Atomic checkpoints of a batched run: one ``.npz`` of pytree leaves (``leaf_000``, ... in
``jax.tree`` order) and ``__meta__``, a JSON string (layout and guarantees: docs/OPTIMIZERS.md).
"""

from __future__ import annotations

import contextlib
import glob
import io
import json
import os
from typing import Any

import jax
import numpy as np

__all__ = ["load", "load_meta", "remove_stale_temporaries", "save"]


def save(path: str | os.PathLike, tree: Any, meta: dict) -> None:
    """Write ``tree`` (a pytree of arrays) and ``meta`` (JSON-able) atomically to ``path``."""
    path = os.fspath(path)
    leaves, treedef = jax.tree.flatten(tree)
    arrays = {f"leaf_{i:03d}": np.asarray(a) for i, a in enumerate(leaves)}
    meta = dict(meta, treedef=str(treedef), n_leaves=len(leaves))
    tmp = f"{os.path.abspath(path)}.{os.urandom(6).hex()}.tmp"  # a name no other save uses
    try:
        with open(tmp, "xb") as fh:  # open()'s mode (umask applied), not mkstemp's 0o600
            np.savez(fh, __meta__=np.array(json.dumps(meta, sort_keys=True)), **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable where the OS allows it
        dfd = os.open(os.path.dirname(tmp), os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def remove_stale_temporaries(path: str | os.PathLike) -> None:
    """Delete the temporary files (``<name>.<random>.tmp`` beside ``path``) that an interrupted
    :func:`save` of ``path`` left. Call it when no other process writes the same checkpoint."""
    for tmp in glob.glob(glob.escape(os.path.abspath(os.fspath(path))) + ".*.tmp"):
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)


def _source(path):
    """A file name, or the bytes of a checkpoint file (another process read it)."""
    return io.BytesIO(path) if isinstance(path, (bytes, bytearray)) else os.fspath(path)


def load_meta(path: str | os.PathLike | bytes) -> dict:
    """The metadata dict stored in the checkpoint at ``path`` (or in these file bytes)."""
    with np.load(_source(path), allow_pickle=False) as z:
        return json.loads(str(z["__meta__"]))


def load(path: str | os.PathLike | bytes, like: Any) -> Any:
    """Read the pytree saved at ``path``, with the structure, shapes and dtypes of ``like``.

    Args:
      path: checkpoint file (or its bytes).
      like: a pytree (arrays or ``jax.ShapeDtypeStruct``) the saved one must match.

    Returns:
      The saved pytree as numpy arrays.
    """
    leaves, treedef = jax.tree.flatten(like)
    with np.load(_source(path), allow_pickle=False) as z:
        meta = json.loads(str(z["__meta__"]))
        if meta.get("treedef") != str(treedef) or meta.get("n_leaves") != len(leaves):
            raise ValueError(f"checkpoint {path}: state structure differs from this run's")
        out = [z[f"leaf_{i:03d}"] for i in range(len(leaves))]
    for i, (a, ref) in enumerate(zip(out, leaves)):
        if a.shape != tuple(ref.shape) or a.dtype != np.dtype(ref.dtype):
            raise ValueError(
                f"checkpoint {path}: leaf {i} is {a.dtype}{a.shape}, "
                f"expected {np.dtype(ref.dtype)}{tuple(ref.shape)}"
            )
    return jax.tree.unflatten(treedef, out)
