"""Whole-body kinematics with Pinocchio on the URDF the MuJoCo model is built from.

MuJoCo simulates the robot; Pinocchio answers the walker's kinematic questions about a *configuration*
(the planned one, not the simulated state): where its centre of mass is, and the robot's mass. Both read the same URDF file, and :class:`Kinematics` maps MuJoCo's ``qpos`` layout (free joint
``[x y z qw qx qy qz]`` then joints by name) onto Pinocchio's (``[x y z qx qy qz qw]``, joints in URDF tree
order).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pinocchio as pin


class Kinematics:
    """Pinocchio model of a floating-base robot, addressed with MuJoCo ``qpos`` vectors (world frame, m)."""

    def __init__(self, urdf: str, joint_names: Sequence[str], joint_qposadr: Sequence[int], root_qposadr: int
                 ) -> None:
        self.model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer())
        self.data = self.model.createData()
        names = list(self.model.names)
        missing = [n for n in joint_names if n not in names]
        if missing:
            raise ValueError(f"joints {missing} are in the MuJoCo model but not in the URDF {urdf}")
        # Pinocchio q index of each named joint, and the MuJoCo qpos address it is read from
        self._pin_idx = np.array([self.model.joints[self.model.getJointId(n)].idx_q for n in joint_names])
        self._mj_idx = np.asarray(joint_qposadr, dtype=int)
        self._root = int(root_qposadr)
        self._q = pin.neutral(self.model)
        self.mass = float(pin.computeTotalMass(self.model))

    def to_pin(self, qpos: np.ndarray) -> np.ndarray:
        """Pinocchio configuration of MuJoCo ``qpos``."""
        q = self._q
        r = self._root
        q[0:3] = qpos[r:r + 3]
        q[3:6] = qpos[r + 4:r + 7]
        q[6] = qpos[r + 3]
        q[self._pin_idx] = qpos[self._mj_idx]
        return q

    def com(self, qpos: np.ndarray) -> np.ndarray:
        """Centre of mass of the whole robot at ``qpos`` (world, m)."""
        return np.array(pin.centerOfMass(self.model, self.data, self.to_pin(qpos)))
