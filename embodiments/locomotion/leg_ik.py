"""Closed-form inverse kinematics of a 6-DoF leg: hip yaw-roll-pitch, knee, ankle pitch-roll.

The chain (Kajita et al., *Introduction to Humanoid Robotics*, sec. 2.5): a hip yaw axis along the pelvis
z axis, hip roll (x) and pitch (y) axes that intersect on it at the *hip point*, a thigh of length ``thigh``
and a shank of length ``shank`` along -z, and ankle pitch (y) and roll (x) axes that intersect at the
*ankle point*. All angles are 0 with the leg straight down and the foot parallel to the pelvis; a
positive knee bends the shank backward.

Foot orientation: ``R_foot = R_pelvis Rz(q0) Rx(q1) Ry(q2 + q3 + q4) Rx(q5)``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class LegSolution:
    """Joint angles (rad) in chain order and whether the target was out of reach (then the leg is
    straightened toward it as far as ``min_knee`` allows)."""

    q: np.ndarray
    reachable: bool


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def solve_leg(hip_point: np.ndarray, pelvis_rot: np.ndarray, ankle_point: np.ndarray, foot_rot: np.ndarray,
              thigh: float, shank: float, min_knee: float = 0.0) -> LegSolution:
    """Joint angles that put the ankle point at ``ankle_point`` with foot orientation ``foot_rot``.

    Args:
        hip_point: world position of the hip roll/pitch intersection (m).
        pelvis_rot: world rotation matrix of the pelvis (3x3).
        ankle_point: world position of the ankle pitch/roll intersection (m).
        foot_rot: world rotation matrix of the foot (3x3).
        thigh, shank: segment lengths (m).
        min_knee: smallest knee angle allowed (rad); keeps the leg off the straight-knee singularity.
    """
    r = foot_rot.T @ (hip_point - ankle_point)  # ankle -> hip, in the foot frame
    c = float(np.linalg.norm(r))
    max_reach = np.sqrt(thigh**2 + shank**2 + 2 * thigh * shank * np.cos(min_knee))
    reachable = c <= max_reach
    c = min(c, max_reach)
    cos_knee = (c * c - thigh * thigh - shank * shank) / (2.0 * thigh * shank)
    knee = float(np.arccos(np.clip(cos_knee, -1.0, 1.0)))
    roll_a = float(np.arctan2(r[1], r[2]))
    # direction of the ankle->hip vector in the (x, z) plane of the shank, before the ankle pitch
    alpha_v = np.arctan2(-thigh * np.sin(knee), shank + thigh * np.cos(knee))
    pitch_a = float(alpha_v - np.arctan2(r[0], np.hypot(r[1], r[2])))
    m = pelvis_rot.T @ foot_rot @ _rx(-roll_a)
    yaw = float(np.arctan2(-m[0, 1], m[1, 1]))
    roll = float(np.arctan2(m[2, 1], -m[0, 1] * np.sin(yaw) + m[1, 1] * np.cos(yaw)))
    pitch_sum = float(np.arctan2(-m[2, 0], m[2, 2]))
    hip_pitch = pitch_sum - knee - pitch_a
    return LegSolution(np.array([yaw, roll, hip_pitch, knee, pitch_a, roll_a]), bool(reachable))
