"""Small rotation and ground-plane helpers shared by the walking controllers (world frame, rad, m)."""

from __future__ import annotations

import mujoco
import numpy as np


def rot(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> np.ndarray:
    """Rotation matrix Rz(yaw) Ry(pitch) Rx(roll)."""
    cy, sy = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    return rz @ ry @ rx


def quat_of(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of rotation matrix ``R``."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R).reshape(-1))
    return q


def mean_yaw(a: float, b: float) -> float:
    """Circular mean of two yaw angles (rad)."""
    return float(np.arctan2(np.sin(a) + np.sin(b), np.cos(a) + np.cos(b)))


def se2_mid(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Midpoint of two ground-plane poses (x, y, yaw): mean position, circular mean yaw."""
    return np.array([0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1]), mean_yaw(a[2], b[2])])


def yaw_of_matrix(R: np.ndarray) -> float:
    """Heading (rad) of a body whose world rotation matrix is ``R`` (its x axis projected on the floor)."""
    return float(np.arctan2(R[1, 0], R[0, 0]))
