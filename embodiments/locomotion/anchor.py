"""Re-anchoring: moving a walking plan (footsteps and CoM preview) rigidly onto where the robot really is.

Feet slip and the base drifts; a plan that is never corrected walks on without the robot. At each landing
(and periodically while standing) the controllers move the whole plan by the ground-plane transform that
takes a planned pose toward its measured counterpart, bounded per correction: a large drift is taken up
over several anchors, never dropped (docs/bdx.md, "Balance").
"""

from __future__ import annotations

import numpy as np

from embodiments.locomotion.gait import GaitPlanner, wrap
from embodiments.locomotion.preview import PreviewController


def move_plan(gait: GaitPlanner, preview: PreviewController, planned: np.ndarray, measured: np.ndarray,
              max_distance: float, max_yaw: float) -> None:
    """Move ``gait`` and ``preview`` rigidly so the ground-plane pose ``planned`` (x, y, yaw) goes toward
    ``measured``: all the way when they are within ``max_distance`` metres and ``max_yaw`` radians, else by
    those amounts."""
    dyaw = float(np.clip(wrap(measured[2] - planned[2]), -max_yaw, max_yaw))
    d = measured[:2] - planned[:2]
    dist = float(np.hypot(d[0], d[1]))
    if dist > max_distance:
        d = d * (max_distance / dist)
    target = planned[:2] + d
    c, s = np.cos(dyaw), np.sin(dyaw)
    rotated = np.array([c * planned[0] - s * planned[1], s * planned[0] + c * planned[1]])
    T = np.array([target[0] - rotated[0], target[1] - rotated[1], dyaw])
    gait.transform(T)
    preview.transform(T)
