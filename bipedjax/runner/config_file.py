"""A model configuration from a file: TOML or JSON of :class:`~bipedjax.Config` fields.

A file holds any subset of the fields, flat; the rest come from ``base``::

    # walk.toml
    step = 10.5          # S, cm
    t_cycle = 1.0        # Tc, s
    lam = 0.8
    lo = [6.0, 0.0, 2.0, 0.0]
    hi = [12.0, 2.0, 4.0, 4.5]
    accel = "ad"
    n_samples = 202

A JSON object works the same; so does a file bipedjax wrote (``results.json``,
``evaluate.json``, ``summary.json``: its ``config`` entry is used). Every value is checked
by :class:`~bipedjax.Config` itself (types, ranges, and the reach of the legs).
"""

from __future__ import annotations

import json
import os
import tomllib
from typing import Any

from bipedjax.model import Config

__all__ = ["load_config", "read_config_fields", "read_table"]


def read_table(path: str | os.PathLike) -> Any:
    """The parsed content of a ``.toml`` or ``.json`` file.

    Raises:
      ValueError: ``"<path>: ..."`` for another extension, a missing or unreadable file, or
        bad TOML/JSON.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".toml", ".json"):
        raise ValueError(f"{path}: use a .toml or a .json file")
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as e:
        raise ValueError(f"{path}: cannot read ({e.strerror or e})") from None
    try:
        return tomllib.loads(raw.decode("utf-8")) if ext == ".toml" else json.loads(raw)
    except (tomllib.TOMLDecodeError, ValueError) as e:
        raise ValueError(f"{path}: not valid {ext[1:].upper()} ({e})") from None


def read_config_fields(path: str | os.PathLike) -> dict[str, Any]:
    """The Config fields a file sets, as a dict (not yet checked against Config).

    Raises:
      ValueError: ``"<path>: ..."`` for a missing or unreadable file, bad TOML/JSON, or a
        file that is not a table/object of fields.
    """
    path = os.fspath(path)
    obj = read_table(path)
    if not isinstance(obj, dict):
        raise ValueError(f"{path}: must be a table of Config fields, got {type(obj).__name__}")
    fmt = obj.get("format")
    if isinstance(fmt, str) and fmt.startswith("bipedjax.") and isinstance(obj.get("config"), dict):
        obj = obj["config"]  # a file bipedjax wrote: its config
    return obj


def load_config(path: str | os.PathLike, base: Config | None = None,
                **overrides: Any) -> Config:
    """``base`` (default ``Config()``) with the fields of the file at ``path``, then ``overrides``.

    Args:
      path: a ``.toml`` or ``.json`` file (module docstring).
      base: the configuration the file changes.
      **overrides: fields that win over the file's (the command line's explicit flags).

    Returns:
      The checked :class:`~bipedjax.Config`.

    Raises:
      ValueError: naming the file and the field: an unknown field, a wrong type, a value out
        of range or bounds the legs cannot reach, e.g.
        ``"walk.toml: Config.t_dsp=2.0: allowed [0.00447761, 0.891045] ..."``.
    """
    path = os.fspath(path)
    fields = read_config_fields(path)
    names = set(Config.__dataclass_fields__)
    unknown = sorted(set(fields) - names)
    if unknown:
        raise ValueError(f"{path}: unknown field {unknown[0]!r}; allowed fields: "
                         f"{', '.join(sorted(names))}")
    d = (base or Config()).to_dict()
    d.update(fields)
    d.update(overrides)
    try:
        return Config.from_dict(d)
    except ValueError as e:
        raise ValueError(f"{path}: {e}") from None
