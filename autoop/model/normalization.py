"""Per-feature normalization of the model's inputs and targets (docs/model.md, "Normalization").

Statistics are fitted once on the training windows and stored in the checkpoint JSON. The model works in
normalized units: ``(x - mean) / std`` per feature, with ``std`` floored at :data:`STD_FLOOR`.

Normalized features (raw units):

* ``human[..., :7]``: head pose in the robot-heading frame, ``x, y, z`` (m) and ``qw, qx, qy, qz``;
  ``human[..., 7]`` (tracked flag, 0/1) is left as it is.
* ``past[..., :10]``: the 10 command channels; ``past[..., 10]`` (mode flag, walk = 1) is left as it is.
* ``future[..., :10]``: the 10 command channels (the diffusion target).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

#: Smallest standard deviation used (a constant feature is divided by this, not by zero).
STD_FLOOR: float = 1e-3
#: Dimensions of the normalized part of each group.
HUMAN_DIM: int = 7
PAST_DIM: int = 10
FUTURE_DIM: int = 10

_FIELDS: dict[str, int] = {
    "human_mean": HUMAN_DIM, "human_std": HUMAN_DIM,
    "past_mean": PAST_DIM, "past_std": PAST_DIM,
    "future_mean": FUTURE_DIM, "future_std": FUTURE_DIM,
}


def _stats(x: np.ndarray, weights: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Mean and floored std over all leading axes of ``x (..., D)``, computed in float64; ``weights`` (one
    per row of the flattened ``x``) count each row that many times."""
    flat = np.asarray(x, dtype=np.float64).reshape(-1, x.shape[-1])
    if flat.shape[0] == 0:
        raise ValueError("cannot fit normalization statistics on zero samples")
    if weights is None:
        mean = flat.mean(axis=0)
        std = flat.std(axis=0)
    else:
        w = np.asarray(weights, dtype=np.float64)[:, None]
        mean = (w * flat).sum(axis=0) / w.sum()
        std = np.sqrt((w * (flat - mean) ** 2).sum(axis=0) / w.sum())
    return mean.astype(np.float32), np.maximum(std, STD_FLOOR).astype(np.float32)


def _affine(t: torch.Tensor, mean: torch.Tensor, std: torch.Tensor, dim: int, inverse: bool) -> torch.Tensor:
    """``(t[..., :dim] - mean) / std`` (or its inverse), later features passed through; input dtype/device."""
    if t.shape[-1] < dim:
        raise ValueError(f"expected a tensor whose last dimension is at least {dim}, got shape {tuple(t.shape)}")
    m = mean.to(dtype=t.dtype, device=t.device)
    s = std.to(dtype=t.dtype, device=t.device)
    head = t[..., :dim]
    head = head * s + m if inverse else (head - m) / s
    if t.shape[-1] == dim:
        return head
    return torch.cat([head, t[..., dim:]], dim=-1)


@dataclass(frozen=True)
class Normalizer:
    """Mean/std of the normalized features (float32 numpy vectors, raw units).

    Attributes:
        human_mean, human_std: ``(7,)`` head pose in the heading frame (m, quaternion components).
        past_mean, past_std: ``(10,)`` past command channels.
        future_mean, future_std: ``(10,)`` future command channels.
    """

    human_mean: np.ndarray
    human_std: np.ndarray
    past_mean: np.ndarray
    past_std: np.ndarray
    future_mean: np.ndarray
    future_std: np.ndarray

    def __post_init__(self) -> None:
        for name, dim in _FIELDS.items():
            arr = np.array(getattr(self, name), dtype=np.float32)
            if arr.shape != (dim,):
                raise ValueError(f"normalizer {name}: expected shape ({dim},), got {arr.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"normalizer {name}: values must be finite")
            if name.endswith("_std") and not (arr > 0).all():
                raise ValueError(f"normalizer {name}: standard deviations must be positive")
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        # float32 torch copies for the per-prediction transforms (building them per call cost ~10 us each)
        object.__setattr__(self, "_torch", {name: torch.from_numpy(getattr(self, name).copy()) for name in _FIELDS})

    @classmethod
    def fit(cls, human: np.ndarray, past: np.ndarray, future: np.ndarray,
            repeats: np.ndarray | None = None) -> Normalizer:
        """Fit on training windows: ``human (S, M, 8)``, ``past (S, M, 11)``, ``future (S, N, 10)``, raw units.

        The human statistics use only tracked frames (``human[..., 7] > 0.5``) when there are any: untracked
        frames repeat the last tracked pose and would bias the spread. ``repeats (S,)`` (non-negative
        integers, not all zero) counts window ``s`` ``repeats[s]`` times, as if it were in the set that often.
        """
        human = np.asarray(human)
        past = np.asarray(past)
        future = np.asarray(future)
        if repeats is not None:
            repeats = np.asarray(repeats)
            if (repeats.shape != (human.shape[0],) or not np.issubdtype(repeats.dtype, np.integer)
                    or (repeats < 0).any() or not repeats.any()):
                raise ValueError(f"normalizer fit: repeats must be {human.shape[0]} non-negative integers, not all "
                                 f"zero (one per window), got shape {repeats.shape} dtype {repeats.dtype}")
        for name, arr, dim in (("human", human, HUMAN_DIM + 1), ("past", past, PAST_DIM + 1),
                               ("future", future, FUTURE_DIM)):
            if arr.ndim != 3 or arr.shape[-1] != dim:
                raise ValueError(f"normalizer fit: {name} must have shape (S, frames, {dim}), got {arr.shape}")
        pose = human[..., :HUMAN_DIM].reshape(-1, HUMAN_DIM)
        tracked = human[..., HUMAN_DIM].reshape(-1) > 0.5

        def per_frame(frames: int) -> np.ndarray | None:
            return None if repeats is None else np.repeat(repeats, frames)

        pose_w = per_frame(human.shape[1])
        if tracked.any():
            pose = pose[tracked]
            pose_w = None if pose_w is None else pose_w[tracked]
        hm, hs = _stats(pose, pose_w)
        pm, ps = _stats(past[..., :PAST_DIM], per_frame(past.shape[1]))
        fm, fs = _stats(future, per_frame(future.shape[1]))
        return cls(hm, hs, pm, ps, fm, fs)

    # ------------------------------------------------------------------------------------------ JSON

    def to_dict(self) -> dict[str, list[float]]:
        """JSON-ready dict of lists (float32 values as Python floats; exact round trip)."""
        return {name: [float(v) for v in getattr(self, name)] for name in _FIELDS}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> Normalizer:
        """Inverse of :meth:`to_dict`; raises ValueError naming the key on a missing/unknown key, a wrong
        length, a non-number, a non-finite value or a non-positive std."""
        if not isinstance(d, Mapping):
            raise ValueError(f"normalizer: expected a JSON object, got {type(d).__name__}")  # noqa: TRY004
        missing = [k for k in _FIELDS if k not in d]
        if missing:
            raise ValueError(f"normalizer: missing key(s) {', '.join(missing)}")
        unknown = sorted(set(d) - set(_FIELDS))
        if unknown:
            raise ValueError(f"normalizer: unknown key(s) {', '.join(map(str, unknown))}")
        values: dict[str, np.ndarray] = {}
        for name, dim in _FIELDS.items():
            v = d[name]
            if not isinstance(v, (list, tuple)) or len(v) != dim:
                raise ValueError(f"normalizer {name}: expected a list of {dim} numbers")
            if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in v):
                raise ValueError(f"normalizer {name}: expected numbers only")
            if not all(math.isfinite(x) for x in v):
                raise ValueError(f"normalizer {name}: values must be finite")
            values[name] = np.asarray(v, dtype=np.float32)
        return cls(**values)

    # ------------------------------------------------------------------------------------------ torch

    def normalize_human(self, t: torch.Tensor) -> torch.Tensor:
        """``(..., 8)`` raw human features -> normalized pose, tracked flag passed through."""
        return _affine(t, self._torch["human_mean"], self._torch["human_std"], HUMAN_DIM, inverse=False)

    def normalize_past(self, t: torch.Tensor) -> torch.Tensor:
        """``(..., 11)`` raw past commands -> normalized channels, mode flag passed through."""
        return _affine(t, self._torch["past_mean"], self._torch["past_std"], PAST_DIM, inverse=False)

    def normalize_future(self, t: torch.Tensor) -> torch.Tensor:
        """``(..., 10)`` raw future channels -> normalized."""
        return _affine(t, self._torch["future_mean"], self._torch["future_std"], FUTURE_DIM, inverse=False)

    def denormalize_future(self, t: torch.Tensor) -> torch.Tensor:
        """``(..., 10)`` normalized future channels -> raw units (no clamping)."""
        return _affine(t, self._torch["future_mean"], self._torch["future_std"], FUTURE_DIM, inverse=True)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Normalizer):
            return NotImplemented
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in _FIELDS)

    __hash__ = None  # type: ignore[assignment]
