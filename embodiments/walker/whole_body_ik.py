"""Joint targets from mink's differential inverse kinematics.

The walker decides where the pelvis goes (the CoM plan) and where each sole goes (the footstep plan); the
IK finds leg joint angles that put the soles there, for legs of any geometry (no closed form needed: G1's
hip axes do not meet in one point). The floating base and the locked joints (upper body) are frozen in the
QP, so the solve is the two legs' inverse kinematics with the robot's joint limits, warm-started from the
last tick's solution; a weak posture task keeps the knees in the crouch they started in.
"""

from __future__ import annotations

from collections.abc import Sequence

import mink
import mujoco
import numpy as np


class SoleIK:
    """Differential IK of the legs onto sole targets, on a copy of the configuration the walker plans.

    Args:
        model: the compiled model (with the ``{left,right}_sole`` sites of :func:`add_sole_sites`).
        sites: the sole site names, left then right.
        frozen_dofs: dof indices the IK must not move (the free joint's six and the locked joints).
        iterations: solves per call; each integrates the velocity over ``dt``.
        posture_cost: weight of the pull toward the reference posture (per rad, relative to 1 per m of sole
            error).
    """

    def __init__(self, model: mujoco.MjModel, sites: Sequence[str], frozen_dofs: Sequence[int], dt: float,
                 iterations: int = 2, posture_cost: float = 1e-2, solver: str = "daqp") -> None:
        self.model = model
        self.configuration = mink.Configuration(model)
        self.soles = [mink.FrameTask(s, "site", position_cost=1.0, orientation_cost=0.5, lm_damping=1e-3)
                      for s in sites]
        self.posture = mink.PostureTask(model, cost=posture_cost)
        self.constraints = [mink.DofFreezingTask(model, dof_indices=list(frozen_dofs))]
        self.limits = [mink.ConfigurationLimit(model)]
        self.dt = dt
        self.iterations = iterations
        self.solver = solver

    def set_posture(self, qpos: np.ndarray) -> None:
        self.posture.set_target(qpos)

    def solve(self, qpos: np.ndarray, soles: Sequence[np.ndarray]) -> np.ndarray:
        """``qpos`` with its free joint and locked joints as given and leg joints that put each sole site at
        its target (4x4 homogeneous transforms, world frame)."""
        conf = self.configuration
        conf.update(qpos)
        for task, T in zip(self.soles, soles):
            task.set_target(mink.SE3.from_matrix(T))
        tasks = [*self.soles, self.posture]
        for _ in range(self.iterations):
            v = mink.solve_ik(conf, tasks, self.dt, self.solver, damping=1e-6, limits=self.limits,
                              constraints=self.constraints)
            conf.integrate_inplace(v, self.dt)
        return conf.q.copy()

    def errors(self) -> list[float]:
        """Position error (m) of each sole after the last solve."""
        return [float(np.linalg.norm(t.compute_error(self.configuration)[:3])) for t in self.soles]
