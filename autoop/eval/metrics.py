"""The paper's simulation metrics (Simulation-Based Evaluation), computed on one rollout.

All poses are world-frame ``(x, y, z, qw, qx, qy, qz)`` rows on the 50 Hz grid; distances and angles are
taken in the ground plane (x-y).

- **Facing Angle Error (FAE, deg)**: mean over frames of the absolute angle between the robot's forward
  direction (the heading of its root) and the vector from the robot root to the human head.
- **Tracking Error (TE, m)**: mean over frames of the ground-plane distance between human head and robot root.
- **Closest approach (m)**: the smallest ground-plane distance between human head and robot root (the
  replayed person is visual only and may walk through the robot).
- **Mean Squared Derivative (MSD, 1/s^2)**: ``mean over k, c of ((x[k+1, c] - x[k, c]) / dt)^2`` over the 10
  continuous channels ``x`` in the interface's normalized units (every channel's range is within [-1, 1]:
  a full stick deflection is 1), ``dt = 0.02 s``. A channel ramping from 0 to 1 in one second adds 1; a
  jump of 0.1 in one frame adds 25.
"""

from __future__ import annotations

import numpy as np

from interface import NUM_CHANNELS, POSE_DIM, ValidationError, yaw_of
from interface.timing import DT


def _poses(poses: np.ndarray, name: str) -> np.ndarray:
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != POSE_DIM or len(p) == 0:
        raise ValidationError(name, f"array of shape {p.shape}", f"expected (T, {POSE_DIM}) with T >= 1")
    if not np.isfinite(p).all():
        raise ValidationError(name, "non-finite values", "poses must be finite")
    return p


def bearings(robot_poses: np.ndarray, human_poses: np.ndarray) -> np.ndarray:
    """``(T,)`` signed bearing (deg, -180..180] of the human head from the robot's heading, in the ground
    plane: + on the robot's left (counter-clockwise), 0 ahead and where human and robot coincide."""
    r = _poses(robot_poses, "robot_poses")
    h = _poses(human_poses, "human_poses")
    if len(r) != len(h):
        raise ValidationError("human_poses", len(h), f"expected {len(r)} frames, as robot_poses")
    d = h[:, :2] - r[:, :2]
    bearing = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - yaw_of(r[:, 3:]))))
    bearing[np.hypot(d[:, 0], d[:, 1]) < 1e-9] = 0.0
    return np.degrees(bearing)


def facing_angles(robot_poses: np.ndarray, human_poses: np.ndarray) -> np.ndarray:
    """``(T,)`` absolute facing angle (deg, 0..180) of each frame; 0 where human and robot coincide."""
    return np.abs(bearings(robot_poses, human_poses))


def facing_angle_error(robot_poses: np.ndarray, human_poses: np.ndarray) -> float:
    """FAE in degrees (see the module docstring)."""
    return float(np.mean(facing_angles(robot_poses, human_poses)))


def tracking_error(robot_poses: np.ndarray, human_poses: np.ndarray) -> float:
    """TE in metres (see the module docstring)."""
    r = _poses(robot_poses, "robot_poses")
    h = _poses(human_poses, "human_poses")
    if len(r) != len(h):
        raise ValidationError("human_poses", len(h), f"expected {len(r)} frames, as robot_poses")
    return float(np.mean(np.hypot(*(h[:, :2] - r[:, :2]).T)))


def closest_approach(robot_poses: np.ndarray, human_poses: np.ndarray) -> float:
    """Smallest ground-plane distance (m) between human head and robot root over the frames. The simulated
    person is visual only (no collisions): a value below the robot's half width means they walked through it."""
    r = _poses(robot_poses, "robot_poses")
    h = _poses(human_poses, "human_poses")
    if len(r) != len(h):
        raise ValidationError("human_poses", len(h), f"expected {len(r)} frames, as robot_poses")
    return float(np.min(np.hypot(*(h[:, :2] - r[:, :2]).T)))


def mean_squared_derivative(axes: np.ndarray, dt: float = DT) -> float:
    """MSD in 1/s^2 of ``(T, 10)`` normalized continuous commands (see the module docstring); 0 for T < 2."""
    x = np.asarray(axes, dtype=np.float64)
    if x.ndim != 2 or x.shape[1] != NUM_CHANNELS:
        raise ValidationError("axes", f"array of shape {x.shape}", f"expected (T, {NUM_CHANNELS})")
    if len(x) < 2:
        return 0.0
    return float(np.mean((np.diff(x, axis=0) / dt) ** 2))
