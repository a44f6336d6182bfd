"""The one error type of a bad setting: :class:`ParamError` (name, value, what is allowed).

Raised at the lowest layer that knows the rule (a :class:`~bipedjax.Config` field, an
optimizer's parameter, a runner argument); its message is ``"name=value: allowed"``. The
command line maps ``name`` to its flag with one table (``bipedjax.cli.errors.PARAM_FLAGS``);
nothing parses the message.
"""

from __future__ import annotations

import difflib
from typing import Any, Iterable

__all__ = ["NO_VALUE", "ParamError", "UnknownNameError", "refuse_unknown"]


class _NoValue:
    def __repr__(self) -> str:
        return "NO_VALUE"


#: The ``value`` of a :class:`ParamError` about a setting as a whole (``"resume: ..."``).
NO_VALUE: Any = _NoValue()


class ParamError(ValueError):
    """A bad value of one setting, raised before any compute starts.

    Attributes:
      name: the setting (a Config field, an optimizer parameter, a runner argument).
      value: the value given (:data:`NO_VALUE` when the message is about the setting).
      allowed: what is allowed, or why the value cannot be used (text).
      owner: where the name lives (``"Config"``; None for call arguments).
    """

    def __init__(
        self,
        name: str,
        value: Any,
        allowed: str,
        *,
        owner: str | None = None,
        shown: str | None = None,
    ):
        """``shown``: the value as the message writes it (default ``repr(value)``)."""
        self.name, self.value, self.allowed, self.owner = name, value, allowed, owner
        head = f"{owner}.{name}" if owner else name
        if value is not NO_VALUE:
            head += "=" + (repr(value) if shown is None else shown)
        super().__init__(f"{head}: {allowed}")

    def __reduce__(self):  # picklable (multi-process runs send errors between processes)
        return (_rebuild, (type(self), self.name, self.value, self.allowed, self.owner, str(self)))


def _rebuild(cls, name, value, allowed, owner, message):
    e = cls.__new__(cls)
    e.name, e.value, e.allowed, e.owner = name, value, allowed, owner
    ValueError.__init__(e, message)
    return e


class UnknownNameError(TypeError, ValueError):
    """A name that is not a field (a misspelt keyword): a TypeError, as Python raises for an
    unexpected keyword argument, and a ValueError, as a bad setting is.

    Attributes:
      name: the unknown name; owner: where it was looked for (``"Config"``);
      suggestion: the nearest known name, or None; known: the known names, sorted.
    """

    def __init__(self, name: str, owner: str, known: Iterable[str]):
        self.name, self.owner, self.known = name, owner, sorted(known)
        near = difflib.get_close_matches(name, self.known, n=1)
        self.suggestion = near[0] if near else None
        hint = f"did you mean {self.suggestion!r}? " if self.suggestion else ""
        super().__init__(
            f"{owner}: unknown field {name!r}; {hint}allowed fields: {', '.join(self.known)}"
        )

    def __reduce__(self):
        return (type(self), (self.name, self.owner, self.known))


def refuse_unknown(given: Iterable[str], known: Iterable[str], owner: str) -> None:
    """Raise :class:`UnknownNameError` for the first (sorted) name of ``given`` not in
    ``known``."""
    known = list(known)
    unknown = sorted(set(given) - set(known))
    if unknown:
        raise UnknownNameError(unknown[0], owner, known)
