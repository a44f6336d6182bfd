"""A model configuration from a file: a flat TOML or JSON table of :class:`~bipedjax.Config` fields.

A file holds any subset of the fields (``step = 10.5``, ``accel = "ad"``, ``lo = [6.0, 0.0,
2.0, 0.0]``); the rest come from ``base``. A file bipedjax wrote (``results.json``,
``evaluate.json``, ``summary.json``) works too: its ``config`` entry is used. Every value is
checked by :class:`~bipedjax.Config` itself (types, ranges, the reach of the legs); docs/CLI.md
has an example.
"""

from __future__ import annotations

import json
import os
import tomllib
from typing import Any

from bipedjax.model import Config

__all__ = ["load_config", "read_table"]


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
      ValueError: naming the file (as :func:`read_table`, or not a table) and the field (an
        unknown field, a wrong type, a value out of range), e.g.
        ``"walk.toml: Config.t_dsp=2.0: allowed [0.00447761, 0.891045] ..."``.
    """
    path = os.fspath(path)
    fields = read_table(path)
    if not isinstance(fields, dict):
        raise ValueError(f"{path}: must be a table of Config fields, got {type(fields).__name__}")
    fmt = fields.get("format")
    if isinstance(fmt, str) and fmt.startswith("bipedjax.") and isinstance(fields.get("config"), dict):
        fields = fields["config"]  # a file bipedjax wrote: its config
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
