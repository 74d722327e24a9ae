"""Poses, quaternions and the robot-heading frame.

Conventions (used everywhere in AutoOp):

* **World frame**: z up, ground plane z = 0, metres.
* **Quaternions**: ``(w, x, y, z)``, unit norm, *sign-canonical*: ``w >= 0`` (and for ``w == 0`` the
  first non-zero of x, y, z is positive), so that equal rotations have equal numbers. This is MuJoCo's
  component order.
* **Pose**: 7 numbers ``(x, y, z, qw, qx, qy, qz)``: position in metres and orientation of a body in
  the world frame. The human pose is the head (hat) pose; the robot pose is the root (pelvis/base) pose.
* **Heading** of a body: the yaw of its x axis projected onto the ground plane,
  ``atan2(R[1, 0], R[0, 0])`` (radians, counter-clockwise from world x).
* **Robot-heading frame**: origin at the robot root projected to the ground (``(x_r, y_r, 0)``), x along
  the robot's heading, z up. A pose expressed in it keeps its height above the ground. This is the frame
  the model sees the human in.

All functions are batched: leading dimensions broadcast, the last is 3, 4 or 7.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from interface.errors import ValidationError

POSE_DIM: int = 7
#: Names of the 7 pose components, in order.
POSE_FIELDS: tuple[str, ...] = ("x", "y", "z", "qw", "qx", "qy", "qz")
#: Default tolerance on ``| |q| - 1 |`` before a quaternion counts as non-unit.
QUAT_NORM_TOL: float = 1e-3


def canonical_quat(q: Any) -> np.ndarray:
    """Flip signs so that w >= 0 (first non-zero component positive when w == 0); no normalization."""
    q = np.array(q, dtype=np.float64)
    if q.ndim == 1:  # one quaternion (the 50 Hz loop's case): plain Python is ~10x faster than the array path
        for c in q:
            if c != 0:
                return -q if c < 0 else q
        return q
    # the first non-zero component, in w, x, y, z order (index 0, a zero, when all are zero)
    first = np.take_along_axis(q, np.argmax(q != 0, axis=-1)[..., None], axis=-1)
    return np.where(first < 0, -q, q)


def normalize_quat(q: Any, tol: float | None = None, where: str | None = None) -> np.ndarray:
    """Unit-norm, sign-canonical copy of ``q``.

    With ``tol`` set, a quaternion whose norm is off 1 by more than ``tol`` raises
    :class:`ValidationError` instead of being rescaled (a corrupt mocap sample, not a rounding error).
    """
    q = np.asarray(q, dtype=np.float64)
    if q.shape[-1:] != (4,):
        raise ValidationError("quaternion", f"array of shape {q.shape}", "expected shape (..., 4) as (w, x, y, z)", where)
    if not np.isfinite(q).all():
        raise ValidationError("quaternion", q.tolist() if q.ndim == 1 else "array", "not finite", where)
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if (norm == 0).any():
        raise ValidationError("quaternion", 0.0, "zero norm", where)
    if tol is not None:
        off = np.abs(norm[..., 0] - 1.0)
        if (off > tol).any():
            idx = tuple(int(i) for i in np.argwhere(off > tol)[0])
            raise ValidationError(
                "quaternion", q[idx].tolist(), f"norm {norm[idx][0]:.6g} is not 1 within {tol:g}",
                where if not idx else f"{where + ', ' if where else ''}index {idx}",
            )
    return canonical_quat(q / norm)


def quat_mul(a: Any, b: Any) -> np.ndarray:
    """Hamilton product ``a * b`` (rotation b first, then a)."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conj(q: Any) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_rotate(q: Any, v: Any) -> np.ndarray:
    """Rotate vectors ``v (..., 3)`` by unit quaternions ``q (..., 4)``."""
    q = np.asarray(q, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * _cross(u, v)
    return v + w * t + _cross(u, t)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of (..., 3) arrays, written out (np.cross costs ~30 us per call on small arrays)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def quat_from_yaw(yaw: Any) -> np.ndarray:
    """Rotation about world z by ``yaw`` radians."""
    yaw = np.asarray(yaw, dtype=np.float64)
    half = 0.5 * yaw
    zeros = np.zeros_like(half)
    return canonical_quat(np.stack([np.cos(half), zeros, zeros, np.sin(half)], axis=-1))


def quat_from_axis_angle(axis: Any, angle: Any) -> np.ndarray:
    """Rotation of ``angle`` radians about the unit ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis, axis=-1, keepdims=True)
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    return canonical_quat(np.concatenate([np.cos(half), np.sin(half) * axis], axis=-1))


def yaw_of(q: Any) -> np.ndarray:
    """Heading (rad) of orientations ``q``: yaw of the body x axis projected on the ground plane.

    Undefined (returns atan2(0, 0) = 0 or a noisy angle) when the body x axis points straight up or down.
    """
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def wrap_angle(a: Any) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    a = np.asarray(a, dtype=np.float64)
    return (a + np.pi) % (2.0 * np.pi) - np.pi


def check_poses(poses: Any, name: str = "pose", tol: float = QUAT_NORM_TOL, where: str | None = None) -> np.ndarray:
    """Validate poses ``(..., 7)``: finite, unit quaternions within ``tol``. Returns float64 poses with
    normalized, sign-canonical quaternions."""
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim == 0 or p.shape[-1] != POSE_DIM:
        raise ValidationError(name, f"array of shape {p.shape}", "expected shape (..., 7) as (x, y, z, qw, qx, qy, qz)", where)
    bad = ~np.isfinite(p)
    if bad.any():
        idx = tuple(int(i) for i in np.argwhere(bad)[0])
        loc = f"index {idx[:-1]}" if idx[:-1] else None
        raise ValidationError(f"{name}.{POSE_FIELDS[idx[-1]]}", float(p[idx]), "not a finite number",
                              ", ".join(s for s in (where, loc) if s) or None)
    out = p.copy()
    out[..., 3:] = normalize_quat(p[..., 3:], tol=tol, where=f"{where + ', ' if where else ''}{name} quaternion")
    return out


def heading_frame(robot_poses: Any) -> tuple[np.ndarray, np.ndarray]:
    """Origin ``(..., 3)`` (root projected to z = 0) and heading ``(...)`` (rad) of robot poses."""
    r = np.asarray(robot_poses, dtype=np.float64)
    origin = r[..., :3].copy()
    origin[..., 2] = 0.0
    return origin, yaw_of(r[..., 3:])


def to_heading_frame(poses: Any, robot_poses: Any) -> np.ndarray:
    """Express world poses ``(..., 7)`` in the robot-heading frame of ``robot_poses (..., 7)``.

    Position: ``Rz(-heading) @ (p - origin)``, so x is ahead of the robot, y to its left, z the height
    above the ground. Orientation: ``q_heading^-1 * q``, sign-canonical.
    """
    p = np.asarray(poses, dtype=np.float64)
    origin, yaw = heading_frame(robot_poses)
    q_inv = quat_conj(quat_from_yaw(yaw))
    pos = quat_rotate(q_inv, p[..., :3] - origin)
    quat = canonical_quat(quat_mul(q_inv, p[..., 3:]))
    return np.concatenate([pos, quat], axis=-1)


def from_heading_frame(local_poses: Any, robot_poses: Any) -> np.ndarray:
    """Inverse of :func:`to_heading_frame`: robot-heading-frame poses back to the world frame."""
    p = np.asarray(local_poses, dtype=np.float64)
    origin, yaw = heading_frame(robot_poses)
    q_h = quat_from_yaw(yaw)
    pos = quat_rotate(q_h, p[..., :3]) + origin
    quat = canonical_quat(quat_mul(q_h, p[..., 3:]))
    return np.concatenate([pos, quat], axis=-1)

