"""The one exception of the studies package: names the file, line and field it is about."""

from __future__ import annotations

from pathlib import Path

from autoop.errors import AutoOpError


class StudyError(AutoOpError):
    """A protocol, schedule or response sheet is malformed, inconsistent, or would be overwritten.

    ``line`` is 1-based (a CSV header is line 1); ``field`` is a column or a TOML key path.
    """

    def __init__(self, path: str | Path, reason: str, line: int | None = None, field: str | None = None) -> None:
        self.path = str(path)
        self.reason = reason
        self.line = line
        self.field = field
        where = []
        if line is not None:
            where.append(f"line {line}")
        if field is not None:
            where.append(f"field {field!r}")
        prefix = f"{', '.join(where)}: " if where else ""
        super().__init__(f"{self.path}: {prefix}{reason}")
