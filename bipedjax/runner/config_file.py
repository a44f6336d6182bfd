"""A robot file: a TOML or JSON table of :class:`~bipedjax.Config` fields, and a ``sim`` table
of :class:`~bipedjax.sim.SimConfig` fields.

A file holds any subset of the fields (``step = 10.5``, ``accel = "ad"``, ``lo = [6.0, 0.0,
2.0, 0.0]``, ``foot_length = 9``); the rest come from ``base``. Its optional ``[sim]`` table
(``kp = 30``, ``friction = 0.8``) sets the physics of the MuJoCo check; the geometry, the
masses and the foot are the Config's alone. A file bipedjax wrote (``results.json``,
``evaluate.json``, ``summary.json``) works too: its ``config`` (and ``sim_config``, where it has
one) entry is used. Every value is checked by the two classes themselves (types, ranges, the
reach of the legs); an unknown name is refused with the nearest one; docs/CLI.md has an example.
"""

from __future__ import annotations

import difflib
import json
import os
import tomllib
from typing import Any

from bipedjax.model import Config
from bipedjax.sim.mjcf import SimConfig

__all__ = ["RobotFileError", "load_config", "load_robot", "read_table"]


class RobotFileError(ValueError):
    """A robot (or grid) file that cannot be used: ``"<path>: <reason>"``.

    Attributes:
      path: the file; reason: what is wrong with it (names the field where one is wrong).
    """

    def __init__(self, path: str, reason: str):
        self.path, self.reason = path, reason
        super().__init__(f"{path}: {reason}")


#: The table of physics settings in a robot file.
SIM_TABLE = "sim"


def read_table(path: str | os.PathLike) -> Any:
    """The parsed content of a ``.toml`` or ``.json`` file.

    Raises:
      RobotFileError: ``"<path>: ..."`` for another extension, a missing or unreadable file, or
        bad TOML/JSON.
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext not in (".toml", ".json"):
        raise RobotFileError(path, "use a .toml or a .json file")
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as e:
        raise RobotFileError(path, f"cannot read ({e.strerror or e})") from None
    try:
        return tomllib.loads(raw.decode("utf-8")) if ext == ".toml" else json.loads(raw)
    except (tomllib.TOMLDecodeError, ValueError) as e:
        raise RobotFileError(path, f"not valid {ext[1:].upper()} ({e})") from None


def load_robot(
    path: str | os.PathLike,
    base: Config | None = None,
    sim_base: SimConfig | None = None,
    **overrides: Any,
) -> tuple[Config, SimConfig]:
    """The robot of the file at ``path``: its Config and its physics settings.

    Args:
      path: a ``.toml`` or ``.json`` file (module docstring).
      base, sim_base: what the file changes (default ``Config()``, ``SimConfig()``).
      **overrides: Config fields that win over the file's (the command line's flags).

    Returns:
      ``(config, sim_config)``, both checked.

    Raises:
      RobotFileError: naming the file (as :func:`read_table`, or not a table) and the field (an
        unknown field with the nearest name, a wrong type, a value out of range), e.g.
        ``"walk.toml: Config.t_dsp=2.0: allowed [0.00447761, 0.891045] ..."`` or
        ``"robot.toml: [sim] SimConfig: unknown field 'kpp'; did you mean 'kp'? ..."``.
    """
    path = os.fspath(path)
    fields = read_table(path)
    if not isinstance(fields, dict):
        raise RobotFileError(path, f"must be a table of Config fields, got {type(fields).__name__}")
    fmt = fields.get("format")
    sim_fields: Any = fields.get(SIM_TABLE, {})
    if (
        isinstance(fmt, str)
        and fmt.startswith("bipedjax.")
        and isinstance(fields.get("config"), dict)
    ):
        sim_fields = fields.get("sim_config", {})  # a file bipedjax wrote: its config
        fields = fields["config"]
    else:
        fields = {k: v for k, v in fields.items() if k != SIM_TABLE}
    names = sorted(Config.__dataclass_fields__)
    for key in sorted(fields):
        if key not in names:
            near = difflib.get_close_matches(key, names + [SIM_TABLE], n=1)
            hint = f"did you mean {near[0]!r}? " if near else ""
            where = (
                " (a physics setting: put it in the [sim] table)"
                if key in SimConfig.__dataclass_fields__
                else ""
            )
            raise RobotFileError(
                path,
                f"unknown field {key!r}{where}; {hint}allowed fields: "
                f"{', '.join(names)}, and a [{SIM_TABLE}] table",
            )
    if not isinstance(sim_fields, dict):
        raise RobotFileError(
            path,
            f"[{SIM_TABLE}] must be a table of SimConfig fields, got {type(sim_fields).__name__}",
        )
    d = (base or Config()).to_dict()
    d.update(fields)
    d.update(overrides)
    try:
        config = Config.from_dict(d)
    except ValueError as e:
        raise RobotFileError(path, str(e)) from None
    try:
        return config, SimConfig.from_dict(sim_fields, base=sim_base)
    except (TypeError, ValueError) as e:
        raise RobotFileError(path, f"[{SIM_TABLE}] {e}") from None


def load_config(path: str | os.PathLike, base: Config | None = None, **overrides: Any) -> Config:
    """The Config of :func:`load_robot` (a ``[sim]`` table is checked and left out)."""
    return load_robot(path, base, **overrides)[0]
