"""Feedback on the measured centre of mass against the CoM plan, as a shift of the pelvis (world frame, m).

The measured CoM's velocity is a first-order filtered finite difference (0.6 old + 0.4 new per tick): the
raw difference of a simulated CoM at 100 Hz is noisy enough to shake the legs.
"""

from __future__ import annotations

import numpy as np


class CoMFeedback:
    """``shift = -(kp (c_meas - c_ref) + kd (v_meas - v_ref))`` in the ground plane, every ``dt`` seconds."""

    def __init__(self, dt: float, kp: float, kd: float) -> None:
        self.dt, self.kp, self.kd = dt, kp, kd
        self.reset()

    def reset(self) -> None:
        self._prev: np.ndarray | None = None
        self.velocity = np.zeros(2)  # the filtered measured CoM velocity (m/s)

    def __call__(self, com_measured: np.ndarray, com_ref: np.ndarray, vel_ref: np.ndarray) -> np.ndarray:
        com_m = np.array(com_measured[:2], dtype=np.float64)
        if self._prev is None:
            self._prev = com_m
        v = (com_m - self._prev) / self.dt
        self._prev = com_m
        self.velocity = 0.6 * self.velocity + 0.4 * v
        return -(self.kp * (com_m - com_ref) + self.kd * (self.velocity - vel_ref))
