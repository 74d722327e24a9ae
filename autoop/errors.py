"""Exceptions of the autoop package. Each names the file (and row, column) it is about."""

from __future__ import annotations

from pathlib import Path

from interface.errors import CrossProcessError


class AutoOpError(CrossProcessError):
    """Base class of errors that the CLI reports as one clear line (exit code 2). They cross process
    boundaries intact (:class:`interface.errors.CrossProcessError`)."""


class DatasetError(AutoOpError):
    """A dataset on disk is missing, corrupt, of another schema version, or was used wrongly."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


class CsvImportError(DatasetError):
    """A row of a CSV log cannot be imported. ``line`` is the 1-based line in the file (header = 1)."""

    def __init__(self, path: str | Path, reason: str, line: int | None = None, column: str | None = None) -> None:
        self.line = line
        self.column = column
        where = []
        if line is not None:
            where.append(f"line {line}")
        if column is not None:
            where.append(f"column {column!r}")
        prefix = f"{', '.join(where)}: " if where else ""
        super().__init__(path, prefix + reason)


class CheckpointError(AutoOpError):
    """A model checkpoint is missing, corrupt, of another schema version, or does not fit its config."""

    def __init__(self, path: str | Path, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")
