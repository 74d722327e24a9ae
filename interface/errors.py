"""Exceptions of the operator-interface schema.

Every error names what was wrong and where, so that a caller several layers up (a CSV importer, a robot
adapter, the model runtime) can report it without adding context of its own.
"""

from __future__ import annotations

import difflib
from collections.abc import Iterable
from typing import Any


def rebuild_error(cls: type, args: tuple, state: dict) -> BaseException:
    """Unpickle an error without calling its ``__init__`` (see :class:`CrossProcessError`)."""
    err = cls.__new__(cls)
    BaseException.__init__(err, *args)
    err.__dict__.update(state)
    return err


class CrossProcessError(Exception):
    """Mixin for errors whose ``__init__`` takes other arguments than their message: they pickle by
    message and attributes, so an error raised in a worker process (``multiprocessing``, Ray) reaches the
    parent as the same error. (By default Python re-calls ``__init__`` with the message alone, which fails,
    and a process pool then waits for ever.)"""

    def __reduce__(self):
        return rebuild_error, (type(self), self.args, dict(self.__dict__))


class InterfaceError(CrossProcessError):
    """Base class of every error raised by :mod:`interface`."""


class ValidationError(InterfaceError, ValueError):
    """A value broke the schema.

    Attributes:
        field: the schema field that was wrong, e.g. ``"axes[walk.vx]"`` or ``"mode"``.
        value: the offending value, as received.
        where: optional location given by the caller (a file and row, a frame index...).
    """

    def __init__(self, field: str, value: Any, reason: str, where: str | None = None) -> None:
        self.field = field
        self.value = value
        self.reason = reason
        self.where = where
        location = f" at {where}" if where else ""
        super().__init__(f"{field}={value!r}{location}: {reason}")


class UnknownNameError(InterfaceError, LookupError):
    """A channel, mode, mood or behavior name that the schema does not know."""

    def __init__(self, kind: str, name: Any, known: Iterable[str], where: str | None = None) -> None:
        self.kind = kind
        self.name = name
        self.known = tuple(known)
        self.where = where
        close = difflib.get_close_matches(str(name), self.known, n=3)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        location = f" at {where}" if where else ""
        super().__init__(
            f"unknown {kind} {name!r}{location}; known {kind}s: {', '.join(self.known)}{hint}"
        )

    def __str__(self) -> str:  # LookupError would otherwise quote the message
        return self.args[0]
