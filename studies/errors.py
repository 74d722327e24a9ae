"""The one exception of the studies package: names the file, line (and column) and field it is about."""

from __future__ import annotations

from pathlib import Path

from interface.errors import CrossProcessError


class StudyError(CrossProcessError):
    """A protocol, schedule or response sheet is malformed, inconsistent, or would be overwritten.

    ``line`` and ``column`` are 1-based (a CSV header is line 1; ``column`` counts characters);
    ``field`` is a column or a TOML key path. The CLI reports it as one clear line (exit code 2), as it does
    ``autoop``'s own errors; it derives from :class:`interface.errors.CrossProcessError`, not from
    ``autoop.errors.AutoOpError``, because ``studies/`` does not import ``autoop``.
    """

    def __init__(self, path: str | Path, reason: str, line: int | None = None, field: str | None = None,
                 column: int | None = None) -> None:
        self.path = str(path)
        self.reason = reason
        self.line = line
        self.column = column
        self.field = field
        where = []
        if line is not None:
            where.append(f"line {line}" + (f", column {column}" if column is not None else ""))
        if field is not None:
            where.append(f"field {field!r}")
        prefix = f"{', '.join(where)}: " if where else ""
        super().__init__(f"{self.path}: {prefix}{reason}")
