"""Small helpers for CLI output: JSON for scripts, aligned tables for people, progress bars on stderr."""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Iterable, Sequence
from typing import Any, TypeVar

from tqdm import tqdm

T = TypeVar("T")


def print_json(obj: Any) -> None:
    """``obj`` as strict JSON: a NaN or an infinity (an empty block's proportion, a one-answer SD) is
    written ``null``, never the bare ``NaN`` that JSON parsers other than Python's refuse (issue 21)."""
    json.dump(json_safe(obj), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")


def json_safe(obj: Any) -> Any:
    """A copy of ``obj`` with every non-finite float replaced by None (tuples become lists)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    rows = [[_fmt(c) for c in r] for r in rows]
    widths = [max(len(h), *(len(r[i]) for r in rows)) if rows else len(h) for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths)), "  ".join("-" * w for w in widths)]
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths)) for r in rows]
    return "\n".join(lines)


def _fmt(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if v is None:
        return "-"
    return str(v)


def progress(items: Iterable[T], desc: str, total: int | None = None, quiet: bool = False) -> Iterable[T]:
    """A tqdm bar on stderr, hidden when ``quiet`` (e.g. with --json) or when stderr is not a terminal."""
    return tqdm(items, desc=desc, total=total, file=sys.stderr, disable=quiet or not sys.stderr.isatty(),
                unit="file", leave=False)
