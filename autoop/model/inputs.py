"""Per-frame model inputs, one definition for training windows and the runtime (docs/model.md "Samples").

- human row ``(8,)``: the human head pose in the heading frame of that frame's own robot root pose
  (``x, y, z, qw, qx, qy, qz``; x forward, y left, z up, metres) + tracked flag (1.0 / 0.0);
- past-command row ``(11,)``: the 10 normalized channels + mode flag (walk = 1.0, stand = 0.0).

Both accept one frame or ``(T, ...)`` arrays of frames.
"""

from __future__ import annotations

import numpy as np

from interface import to_heading_frame


def human_rows(human_world: np.ndarray, robot_world: np.ndarray, tracked: np.ndarray | bool) -> np.ndarray:
    """``(..., 8)`` float32 rows from world head poses and world robot root poses ``(..., 7)``."""
    local = to_heading_frame(human_world, robot_world)
    out = np.empty(local.shape[:-1] + (8,), dtype=np.float32)
    out[..., :7] = local
    out[..., 7] = tracked
    return out


def past_rows(axes: np.ndarray, walk: np.ndarray | bool) -> np.ndarray:
    """``(..., 11)`` float32 rows from ``(..., 10)`` channel values and the walk flag."""
    axes = np.asarray(axes)
    out = np.empty(axes.shape[:-1] + (11,), dtype=np.float32)
    out[..., :10] = axes
    out[..., 10] = walk
    return out
