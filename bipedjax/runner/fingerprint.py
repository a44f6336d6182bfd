"""The fingerprint of a training: everything that decides its numbers, to check a resume against.

:meth:`bipedjax.runner.TrainSpec.fingerprint` adds :func:`versions` (the bipedjax and jax
versions and :func:`code_hash`, a hash of the code that computes the numbers) to the
settings; :func:`first_difference` names the first setting a saved one differs in
(docs/CLI.md, "Checkpoints, --resume and the fingerprint").
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
from typing import Any

import jax

import bipedjax
from bipedjax.errors import NO_VALUE, ParamError

__all__ = ["CODE_PACKAGES", "code_hash", "first_difference", "flatten", "refuse_other_settings"]

#: The packages whose source decides the numbers (hashed by :func:`code_hash`).
CODE_PACKAGES = ("model", "optimizers")

_MISSING = "<missing>"


@functools.lru_cache(maxsize=1)
def code_hash() -> str:
    """``"sha256:<16 hex>"`` of the ``.py`` files of :data:`CODE_PACKAGES` (names and bytes)."""
    root = os.path.dirname(os.path.abspath(bipedjax.__file__))
    h = hashlib.sha256()
    for pkg in CODE_PACKAGES:
        base = os.path.join(root, pkg)
        for dirpath, dirnames, filenames in os.walk(base):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for name in sorted(f for f in filenames if f.endswith(".py")):
                p = os.path.join(dirpath, name)
                h.update(os.path.relpath(p, root).replace(os.sep, "/").encode() + b"\0")
                with open(p, "rb") as fh:
                    h.update(fh.read() + b"\0")
    return "sha256:" + h.hexdigest()[:16]


def versions() -> dict[str, Any]:
    """The versions and code hash part of a fingerprint."""
    return {"bipedjax": bipedjax.__version__, "jax": jax.__version__, "code": code_hash()}


def flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    """Nested dicts as one dict of dotted keys (``config.accel``), in insertion order."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}.{k}" if prefix else str(k)
        if isinstance(v, dict) and v:
            out.update(flatten(v, key))
        else:
            out[key] = v
    return out


def first_difference(saved: Any, wanted: dict) -> tuple[str, Any, Any] | None:
    """The first setting (in ``wanted``'s order) whose saved value differs: (key, saved, wanted).

    Both sides are compared as they read back from JSON (tuples as lists). A saved
    fingerprint that is missing or not a dict differs at ``"fingerprint"``.
    """
    wanted = json.loads(json.dumps(wanted))
    if not isinstance(saved, dict):
        return ("fingerprint", _MISSING if saved is None else saved, "(this version's)")
    have, want = flatten(saved), flatten(wanted)
    for k, v in want.items():
        if have.get(k, _MISSING) != v:
            return (k, have.get(k, _MISSING), v)
    for k, v in have.items():
        if k not in want:
            return (k, v, _MISSING)
    return None


def refuse_other_settings(
    path: str,
    saved: Any,
    wanted: dict,
    fix: str = "use the same settings, or another output folder",
) -> None:
    """Raise ``ParamError("resume", ...)`` naming the first setting in which the fingerprint
    ``saved`` (of the file at ``path``) differs from ``wanted``, both values, and ``fix``."""
    diff = first_difference(saved, wanted)
    if diff is not None:
        key, old, new = diff
        raise ParamError(
            "resume",
            NO_VALUE,
            f"{path} was made with {key}={old!r}, this run has {key}={new!r}; {fix}",
        )
