"""Command frames (one 50 Hz tick of operator input) and their batched array form.

A :class:`CommandFrame` is what one gamepad tick carries: the 10 continuous channels, the active mode,
and at most one behavior *event* (the button pressed on that frame, else ``None``). A
:class:`CommandBatch` holds T frames as arrays for learning: ``axes (T, 10) float32``, ``mode (T,) int8``
(index into :data:`interface.modes.MODES`), ``behavior (T,) int16`` (behavior id, 0 = none), and
``t (T,) float64`` seconds.

Both are validated on construction: an invalid command cannot exist as one of these objects.
"""

from __future__ import annotations

import json
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from interface.behaviors import (
    BEHAVIOR_NAMES,
    NONE,
    NUM_BEHAVIOR_CLASSES,
    behavior_id,
    behavior_name,
    check_behavior_mode,
)
from interface.channels import CHANNEL_NAMES, NUM_CHANNELS
from interface.errors import ValidationError
from interface.modes import MODES, SAFE_MODE, mode_index, mode_name
from interface.validation import NEUTRAL, ClampReport, clamp_axes, validate_axes


def _finite_time(t: Any, where: str | None) -> float:
    try:
        value = float(t)
    except (TypeError, ValueError):
        raise ValidationError("t", t, "expected a time in seconds", where) from None
    if not np.isfinite(value):
        raise ValidationError("t", t, "not a finite number", where)
    return value


@dataclass(frozen=True, eq=False)
class CommandFrame:
    """One tick of operator commands.

    Attributes:
        t: time in seconds on the session clock.
        axes: read-only float64 vector of the 10 channels, in :data:`CHANNEL_NAMES` order, normalized.
        mode: ``"walk"`` or ``"stand"``.
        behavior: name of the behavior triggered on this frame, or ``None``.
    """

    t: float
    axes: np.ndarray
    mode: str = "walk"
    behavior: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "t", _finite_time(self.t, None))
        axes = np.array(validate_axes(self.axes), dtype=np.float64)
        if axes.shape != (NUM_CHANNELS,):
            raise ValidationError("axes", f"array of shape {axes.shape}", f"expected shape ({NUM_CHANNELS},)")
        axes.setflags(write=False)
        object.__setattr__(self, "axes", axes)
        mode_index(self.mode)
        behavior = None if self.behavior in (None, NONE) else self.behavior
        behavior_id(behavior)
        check_behavior_mode(behavior, self.mode)
        object.__setattr__(self, "behavior", behavior)

    @classmethod
    def clamped(
        cls, t: float, axes: Any, mode: str = "walk", behavior: str | None = None
    ) -> tuple[CommandFrame, ClampReport]:
        """Build a frame after clamping ``axes`` into range; returns the frame and what was clamped."""
        values, report = clamp_axes(axes)
        return cls(t, values, mode, behavior), report

    @classmethod
    def neutral(cls, t: float = 0.0, mode: str = "walk") -> CommandFrame:
        """All channels at neutral, no event."""
        return cls(t, NEUTRAL, mode, None)

    def axis(self, name: str) -> float:
        """Value of channel ``name``."""
        from interface.channels import channel_index

        return float(self.axes[channel_index(name)])

    def replace(self, **changes: Any) -> CommandFrame:
        """A copy with some fields changed (validated again)."""
        fields = {"t": self.t, "axes": self.axes, "mode": self.mode, "behavior": self.behavior}
        fields.update(changes)
        return CommandFrame(**fields)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CommandFrame):
            return NotImplemented
        return (
            self.t == other.t
            and np.array_equal(self.axes, other.axes)
            and self.mode == other.mode
            and self.behavior == other.behavior
        )

    __hash__ = None  # type: ignore[assignment]  # compared by its arrays: not hashable

    def __repr__(self) -> str:
        nz = {n: round(float(v), 4) for n, v in zip(CHANNEL_NAMES, self.axes) if v != 0.0}
        return f"CommandFrame(t={self.t:.3f}, mode={self.mode!r}, behavior={self.behavior!r}, axes={nz})"

    def to_dict(self) -> dict[str, Any]:
        """Plain dict: ``{"t", "axes": {channel: value}, "mode", "behavior"}``."""
        return {
            "t": self.t,
            "axes": {n: float(v) for n, v in zip(CHANNEL_NAMES, self.axes)},
            "mode": self.mode,
            "behavior": self.behavior,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], where: str | None = None) -> CommandFrame:
        """Inverse of :meth:`to_dict`. ``axes`` may be a mapping (missing channels neutral) or a list."""
        if not isinstance(d, Mapping):
            raise ValidationError("command", d, "expected a mapping", where)
        unknown = set(d) - {"t", "axes", "mode", "behavior"}
        if unknown:
            raise ValidationError("command", sorted(unknown), "unknown keys (expected t, axes, mode, behavior)", where)
        for key in ("t", "axes"):
            if key not in d:
                raise ValidationError(key, None, "missing", where)
        try:
            return cls(d["t"], d["axes"], d.get("mode", "walk"), d.get("behavior"))
        except ValidationError as e:
            if where and not e.where:
                raise ValidationError(e.field, e.value, e.reason, where) from None
            raise

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, text: str, where: str | None = None) -> CommandFrame:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValidationError("command", text[:80], f"not valid JSON ({e})", where) from None
        return cls.from_dict(d, where)


def safe_stand(t: float = 0.0) -> CommandFrame:
    """The safe-stand command: every channel neutral, stand mode, no behavior."""
    return CommandFrame(t, NEUTRAL, SAFE_MODE, None)


@dataclass(frozen=True, eq=False)
class CommandBatch:
    """T command frames as arrays (the learning form).

    Attributes:
        t: ``(T,)`` float64 seconds, strictly increasing.
        axes: ``(T, 10)`` float32 normalized channels.
        mode: ``(T,)`` int8 mode codes (index into ``MODES``).
        behavior: ``(T,)`` int16 behavior ids (0 = none): an event on that frame.
    """

    t: np.ndarray
    axes: np.ndarray
    mode: np.ndarray
    behavior: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        if t.ndim != 1:
            raise ValidationError("t", f"array of shape {t.shape}", "expected shape (T,)")
        n = t.shape[0]
        if not np.isfinite(t).all():
            i = int(np.argwhere(~np.isfinite(t))[0, 0])
            raise ValidationError("t", float(t[i]), "not a finite number", f"frame {i}")
        if n > 1 and not (np.diff(t) > 0).all():
            i = int(np.argwhere(np.diff(t) <= 0)[0, 0]) + 1
            raise ValidationError("t", float(t[i]), f"not after the previous time {t[i - 1]!r}", f"frame {i}")
        axes = np.asarray(self.axes)
        if axes.shape != (n, NUM_CHANNELS):
            raise ValidationError("axes", f"array of shape {axes.shape}", f"expected shape ({n}, {NUM_CHANNELS})")
        validate_axes(axes)
        mode = self._codes("mode", self.mode, n, len(MODES), np.int8)
        beh = self._codes("behavior", self.behavior, n, NUM_BEHAVIOR_CLASSES, np.int16)
        for i in np.flatnonzero(beh > 0):  # earliest offending frame first
            check_behavior_mode(BEHAVIOR_NAMES[beh[i]], MODES[mode[i]], f"frame {int(i)}")
        for name, arr in (("t", t), ("axes", axes.astype(np.float32)), ("mode", mode), ("behavior", beh)):
            frozen = np.array(arr)
            frozen.setflags(write=False)
            object.__setattr__(self, name, frozen)

    @staticmethod
    def _codes(name: str, values: Any, n: int, count: int, dtype: type) -> np.ndarray:
        arr = np.asarray(values)
        if arr.shape != (n,):
            raise ValidationError(name, f"array of shape {arr.shape}", f"expected shape ({n},)")
        if arr.dtype.kind not in "iub":
            if arr.dtype.kind == "f" and np.isfinite(arr).all() and (arr == np.round(arr)).all():
                arr = arr.astype(np.int64)
            else:
                bad = int(np.argwhere(~np.isfinite(arr) | (arr != np.round(arr)))[0, 0]) if arr.dtype.kind == "f" else 0
                raise ValidationError(name, arr[bad].item(), "expected integer codes", f"frame {bad}")
        bad = (arr < 0) | (arr >= count)
        if bad.any():
            i = int(np.argwhere(bad)[0, 0])
            raise ValidationError(name, int(arr[i]), f"code must be in 0..{count - 1}", f"frame {i}")
        return arr.astype(dtype)

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def __getitem__(self, i: int) -> CommandFrame:
        return CommandFrame(
            float(self.t[i]), self.axes[i].astype(np.float64), MODES[int(self.mode[i])],
            None if self.behavior[i] == 0 else BEHAVIOR_NAMES[int(self.behavior[i])],
        )

    def __iter__(self) -> Iterator[CommandFrame]:
        return (self[i] for i in range(len(self)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CommandBatch):
            return NotImplemented
        return all(np.array_equal(getattr(self, k), getattr(other, k)) for k in ("t", "axes", "mode", "behavior"))

    __hash__ = None  # type: ignore[assignment]  # compared by its arrays: not hashable

    def slice(self, start: int, stop: int) -> CommandBatch:
        return CommandBatch(self.t[start:stop], self.axes[start:stop], self.mode[start:stop], self.behavior[start:stop])

    @classmethod
    def from_frames(cls, frames: Sequence[CommandFrame]) -> CommandBatch:
        """Stack frames into arrays (the axes are stored as float32)."""
        return cls(
            np.array([f.t for f in frames], dtype=np.float64),
            np.array([f.axes for f in frames], dtype=np.float32).reshape(len(frames), NUM_CHANNELS),
            np.array([mode_index(f.mode) for f in frames], dtype=np.int8),
            np.array([behavior_id(f.behavior) for f in frames], dtype=np.int16),
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain dict of lists: ``t``, ``axes`` as ``{channel: [...]}``, ``mode`` and ``behavior`` names."""
        return {
            "t": self.t.tolist(),
            "axes": {n: self.axes[:, i].astype(float).tolist() for i, n in enumerate(CHANNEL_NAMES)},
            "mode": [MODES[int(m)] for m in self.mode],
            "behavior": [None if b == 0 else BEHAVIOR_NAMES[int(b)] for b in self.behavior],
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> CommandBatch:
        """Inverse of :meth:`to_dict`; every channel must be present."""
        for key in ("t", "axes", "mode", "behavior"):
            if key not in d:
                raise ValidationError(key, None, "missing")
        t = np.asarray(d["t"], dtype=np.float64)
        axes_d = d["axes"]
        if not isinstance(axes_d, Mapping):
            raise ValidationError("axes", type(axes_d).__name__, "expected {channel: [values]}")
        unknown = set(axes_d) - set(CHANNEL_NAMES)
        if unknown:
            from interface.channels import channel

            channel(min(unknown))
        missing = [n for n in CHANNEL_NAMES if n not in axes_d]
        if missing:
            raise ValidationError(f"axes[{missing[0]}]", None, "missing channel")
        axes = np.stack([np.asarray(axes_d[n], dtype=np.float64) for n in CHANNEL_NAMES], axis=-1)
        mode = np.array([mode_index(m, f"frame {i}") for i, m in enumerate(d["mode"])], dtype=np.int8)
        beh = np.array([behavior_id(b, f"frame {i}") for i, b in enumerate(d["behavior"])], dtype=np.int16)
        return cls(t, axes, mode, beh)

    def to_json(self) -> str:
        return json.dumps(self.to_dict())

    @classmethod
    def from_json(cls, text: str) -> CommandBatch:
        try:
            d = json.loads(text)
        except json.JSONDecodeError as e:
            raise ValidationError("commands", text[:80], f"not valid JSON ({e})") from None
        return cls.from_dict(d)


def mode_names(codes: np.ndarray) -> list[str]:
    """Names of an array of mode codes."""
    return [mode_name(int(c)) for c in codes]


def behavior_names(ids: np.ndarray) -> list[str]:
    """Names of an array of behavior ids (``"none"`` for 0)."""
    return [behavior_name(int(b)) for b in ids]
