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


_BOM = b"\xef\xbb\xbf"


def decode_utf8(path: str | Path, data: bytes) -> str:
    """``data`` (the bytes of ``path``; a leading UTF-8 byte-order mark is dropped) as text, or a
    :class:`StudyError` naming the line and column (1-based, in characters) of the first byte that is not
    UTF-8, and its offset in the file."""
    skip = len(_BOM) if data.startswith(_BOM) else 0
    body = data[skip:]
    try:
        return body.decode("utf-8")
    except UnicodeDecodeError as e:
        line_start = body.rfind(b"\n", 0, e.start) + 1
        line = body.count(b"\n", 0, e.start) + 1
        column = len(body[line_start:e.start].decode("utf-8")) + 1
        bad = body[e.start:e.end].hex(" ")
        raise StudyError(path, f"corrupt file: not UTF-8 text (byte 0x{bad}: {e.reason}, at byte {e.start + skip} "
                               "of the file); save it as UTF-8", line=line, column=column) from None
