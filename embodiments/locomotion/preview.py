"""ZMP preview control of the linear inverted pendulum (cart-table model; Kajita et al. 2003).

The centre of mass moves at constant height ``com_height``; its state per horizontal axis is
``(c, c', c'')`` and the input is the jerk. The zero-moment point is ``p = c - com_height / g * c''``.
Gains minimise ``sum Qe (p - p_ref)^2 + R u^2`` over an infinite horizon with ``horizon`` samples of the
future reference known (Katayama's integral-action form), solved with scipy's discrete Riccati solver.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_discrete_are

GRAVITY = 9.81


@dataclass(frozen=True)
class PreviewGains:
    dt: float
    com_height: float
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Gi: float
    Gx: np.ndarray
    Gd: np.ndarray  # (horizon,) gains on p_ref[k+1 .. k+horizon]

    @property
    def horizon(self) -> int:
        return int(self.Gd.shape[0])


def preview_gains(dt: float, com_height: float, preview_time: float = 1.2, qe: float = 1.0,
                  r: float = 1e-6) -> PreviewGains:
    """Gains for sample time ``dt`` (s), pendulum height (m) and ``preview_time`` (s) of future reference."""
    A = np.array([[1.0, dt, dt * dt / 2.0], [0.0, 1.0, dt], [0.0, 0.0, 1.0]])
    B = np.array([[dt**3 / 6.0], [dt * dt / 2.0], [dt]])
    C = np.array([[1.0, 0.0, -com_height / GRAVITY]])
    # augmented system on (sum of tracking error, state increments)
    At = np.zeros((4, 4))
    At[0, 0] = 1.0
    At[0, 1:] = (C @ A)[0]
    At[1:, 1:] = A
    Bt = np.zeros((4, 1))
    Bt[0, 0] = (C @ B)[0, 0]
    Bt[1:, :] = B
    Q = np.zeros((4, 4))
    Q[0, 0] = qe
    R = np.array([[r]])
    P = solve_discrete_are(At, Bt, Q, R)
    K = np.linalg.solve(R + Bt.T @ P @ Bt, Bt.T @ P)  # (1, 4)
    gi = float(K[0, 0])
    gx = K[0, 1:].copy()
    Ac = At - Bt @ (K @ At)
    I_t = np.array([[1.0], [0.0], [0.0], [0.0]])
    n = int(round(preview_time / dt))
    gd = np.zeros(n)
    X = -Ac.T @ P @ I_t
    for j in range(n):
        gd[j] = float(np.linalg.solve(R + Bt.T @ P @ Bt, Bt.T @ X)[0, 0])
        X = Ac.T @ X
    return PreviewGains(dt, com_height, A, B, C, gi, gx, gd)


class PreviewController:
    """Tracks a ZMP reference on x and y at once; state ``(3, 2)``: position, velocity, acceleration."""

    def __init__(self, gains: PreviewGains, com_xy: np.ndarray) -> None:
        self.g = gains
        self.reset(com_xy)

    def reset(self, com_xy: np.ndarray, com_vel_xy: np.ndarray | None = None) -> None:
        self.state = np.zeros((3, 2))
        self.state[0] = com_xy
        if com_vel_xy is not None:
            self.state[1] = com_vel_xy
        self._err_sum = np.zeros(2)

    def transform(self, T: np.ndarray) -> None:
        """Move the CoM state rigidly by the ground-plane transform ``T`` = (dx, dy, dyaw) about the origin."""
        c, s = np.cos(T[2]), np.sin(T[2])
        R = np.array([[c, -s], [s, c]])
        self.state = self.state @ R.T
        self.state[0] += T[:2]
        self._err_sum = R @ self._err_sum

    @property
    def zmp(self) -> np.ndarray:
        return (self.g.C @ self.state)[0]

    def step(self, zmp_ref: np.ndarray) -> np.ndarray:
        """Advance one sample. ``zmp_ref (horizon + 1, 2)``: reference now and over the preview window.
        Returns the new CoM position (2,)."""
        g = self.g
        err = self.zmp - zmp_ref[0]
        self._err_sum += err
        u = -g.Gi * self._err_sum - g.Gx @ self.state - g.Gd @ zmp_ref[1:g.horizon + 1]
        self.state = g.A @ self.state + g.B @ u[None, :]
        return self.state[0].copy()
