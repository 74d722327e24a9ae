"""Validation and clamping of continuous command vectors.

Strict validation rejects a vector with NaN/inf, the wrong shape or a value outside its channel's range,
naming the channel and the value. Clamping is for sources known to overshoot slightly (filters, learned
models): it still rejects NaN/inf and wrong shapes, but brings out-of-range values to the boundary and
*reports* how many it moved, per channel, so nothing is hidden.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from interface.channels import CHANNEL_NAMES, CHANNELS, NUM_CHANNELS, channel_index
from interface.errors import ValidationError

#: Per-channel lower and upper bounds, in vector order.
LOW: np.ndarray = np.array([c.low for c in CHANNELS], dtype=np.float64)
HIGH: np.ndarray = np.array([c.high for c in CHANNELS], dtype=np.float64)
NEUTRAL: np.ndarray = np.array([c.neutral for c in CHANNELS], dtype=np.float64)
for _a in (LOW, HIGH, NEUTRAL):
    _a.setflags(write=False)


@dataclass(frozen=True)
class ClampReport:
    """How many values a clamp moved: ``total`` and a count per channel name (only channels > 0)."""

    total: int = 0
    per_channel: Mapping[str, int] = field(default_factory=dict)

    def __bool__(self) -> bool:
        return self.total > 0

    def __add__(self, other: ClampReport) -> ClampReport:
        merged = dict(self.per_channel)
        for k, v in other.per_channel.items():
            merged[k] = merged.get(k, 0) + v
        return ClampReport(self.total + other.total, merged)

    def to_dict(self) -> dict[str, Any]:
        return {"total": self.total, "per_channel": dict(self.per_channel)}


def axes_from_mapping(values: Mapping[str, float], where: str | None = None) -> np.ndarray:
    """Build a full vector from ``{channel name: value}``; missing channels take their neutral value."""
    out = NEUTRAL.copy()
    for name, v in values.items():
        out[channel_index(name, where)] = _as_float(f"axes[{name}]", v, where)
    return out


def _as_float(fieldname: str, v: Any, where: str | None) -> float:
    if isinstance(v, bool):
        raise ValidationError(fieldname, v, "expected a number, got a bool", where)
    try:
        return float(v)
    except (TypeError, ValueError):
        raise ValidationError(fieldname, v, "expected a number", where) from None


def _as_array(axes: Any, where: str | None) -> np.ndarray:
    if isinstance(axes, Mapping):
        return axes_from_mapping(axes, where)
    try:
        arr = np.asarray(axes, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValidationError("axes", axes, "expected a numeric array", where) from None
    return arr


def _check_shape_finite(arr: np.ndarray, where: str | None) -> None:
    if arr.ndim == 0 or arr.shape[-1] != NUM_CHANNELS:
        raise ValidationError(
            "axes", f"array of shape {arr.shape}",
            f"expected shape (..., {NUM_CHANNELS}) in channel order {', '.join(CHANNEL_NAMES)}", where,
        )
    bad = ~np.isfinite(arr)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        raise ValidationError(
            f"axes[{CHANNEL_NAMES[idx[-1]]}]", float(arr[idx]), "not a finite number", _join(where, idx[:-1])
        )


def _join(where: str | None, row: tuple[int, ...]) -> str | None:
    if not row:
        return where
    frame = "frame " + ",".join(str(i) for i in row)
    return f"{where}, {frame}" if where else frame


def validate_axes(axes: Any, where: str | None = None) -> np.ndarray:
    """Check a command vector (shape ``(10,)``) or batch (``(..., 10)``); return it as float64.

    Accepts an array-like in channel order or a ``{channel name: value}`` mapping (missing channels
    neutral). Raises :class:`ValidationError` naming the first bad channel, its value and frame.
    """
    arr = _as_array(axes, where)
    _check_shape_finite(arr, where)
    out = (arr < LOW) | (arr > HIGH)
    if out.any():
        idx = tuple(int(i) for i in np.argwhere(out)[0])
        c = CHANNELS[idx[-1]]
        raise ValidationError(
            f"axes[{c.name}]", float(arr[idx]), f"outside the {c.kind} range [{c.low:g}, {c.high:g}]",
            _join(where, idx[:-1]),
        )
    return arr


def clamp_axes(axes: Any, where: str | None = None) -> tuple[np.ndarray, ClampReport]:
    """Clamp a vector or batch into range; NaN/inf and wrong shapes are still errors.

    Returns the clamped float64 array and a :class:`ClampReport` of how many values moved.
    """
    arr = _as_array(axes, where)
    _check_shape_finite(arr, where)
    clamped = np.clip(arr, LOW, HIGH)
    moved = (clamped != arr).reshape(-1, NUM_CHANNELS).sum(axis=0)
    per = {CHANNEL_NAMES[i]: int(n) for i, n in enumerate(moved) if n}
    return clamped, ClampReport(int(moved.sum()), per)
