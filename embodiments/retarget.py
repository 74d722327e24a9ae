"""Retargeting task-space behavior frames (:mod:`embodiments.task_space`) onto a robot's joints with mink.

Given a configuration (the one the robot's controller is about to command) and a :class:`TaskFrame`, the
retargeter moves only the joints it is given (a neck, a waist, arms) so that the gaze body's orientation
turns by the frame's gaze angles about the heading frame and each hand body moves by its displacement, from
where they are in that configuration. Everything else (the floating base, the legs) is frozen in the QP;
joint limits are mink's ``ConfigurationLimit``; a posture task holds the unused freedom at the
configuration's own values.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import mink
import mujoco
import numpy as np

from embodiments.locomotion.frames import rot
from embodiments.task_space import TaskFrame


class TaskRetargeter:
    """mink IK from task-space frames to joint angles (see the module docstring).

    Args:
        model: the robot's compiled model.
        gaze_body: the body whose orientation is the robot's gaze (its head, or its torso without a neck).
        hands: side -> hand body; empty for a robot without hands.
        joints: the joints the retargeter may move.
        iterations: IK iterations per call.
    """

    def __init__(self, model: mujoco.MjModel, gaze_body: str, hands: Mapping[str, str], joints: Sequence[str],
                 iterations: int = 3, dt: float = 0.01) -> None:
        self.model = model
        self.configuration = mink.Configuration(model)
        self.gaze_body = gaze_body
        self.hands = dict(hands)
        moving = {int(model.jnt_dofadr[model.joint(j).id]) for j in joints}
        frozen = [d for d in range(model.nv) if d not in moving]
        # the look direction is the gaze body's x axis: its roll about that axis is free (a neck without a
        # roll joint cannot turn and pitch the head about the heading frame's axes without some roll)
        self.gaze_task = mink.FrameTask(gaze_body, "body", position_cost=0.0, orientation_cost=[0.0, 1.0, 1.0],
                                        lm_damping=1e-3)
        gaze_id = model.body(gaze_body).id
        # hands on a chain through the gaze body (a waist that turns the torso) turn with it
        self._carried = {s: _descends(model, model.body(b).id, gaze_id) for s, b in self.hands.items()}
        self.hand_tasks = {s: mink.FrameTask(b, "body", position_cost=1.0, orientation_cost=0.0, lm_damping=1e-3)
                           for s, b in self.hands.items()}
        self.posture = mink.PostureTask(model, cost=1e-2)
        self.constraints = [mink.DofFreezingTask(model, dof_indices=frozen)] if frozen else []
        self.limits = [mink.ConfigurationLimit(model)]
        self.iterations = iterations
        self.dt = dt
        self._targets: dict[str, np.ndarray] = {}

    def solve(self, qpos: np.ndarray, frame: TaskFrame, heading: float) -> np.ndarray:
        """``qpos`` with the retargeter's joints moved to play ``frame``; ``heading`` is the robot's heading
        (rad, world) that defines the frame's axes."""
        conf = self.configuration
        conf.update(qpos)
        self.posture.set_target(qpos)
        H = rot(heading)
        gaze = H @ rot(frame.gaze[0], frame.gaze[1]) @ H.T  # turn about the heading frame's z, then y
        G0 = conf.get_transform_frame_to_world(self.gaze_body, "body")
        R0, o = G0.rotation().as_matrix(), G0.translation()
        T = np.eye(4)
        T[:3, :3] = gaze @ R0
        self.gaze_task.set_target(mink.SE3.from_matrix(T))
        self._targets = {"gaze": T[:3, :3]}
        tasks: list[mink.Task] = [self.gaze_task, self.posture]
        for side, task in self.hand_tasks.items():
            p0 = conf.get_transform_frame_to_world(self.hands[side], "body").translation()
            if self._carried[side]:
                p0 = o + gaze @ (p0 - o)
            Th = np.eye(4)
            Th[:3, 3] = p0 + H @ np.asarray(frame.hands.get(side, (0.0, 0.0, 0.0)))
            task.set_target(mink.SE3.from_matrix(Th))
            self._targets[side] = Th[:3, 3]
            tasks.append(task)
        for _ in range(self.iterations):
            v = mink.solve_ik(conf, tasks, self.dt, "daqp", damping=1e-6, limits=self.limits,
                              constraints=self.constraints)
            conf.integrate_inplace(v, self.dt)
        return conf.q.copy()

    def errors(self) -> dict[str, float]:
        """How far the last solve's configuration is from its targets: ``gaze`` (rad, :func:`look_error`)
        and each hand (m)."""
        conf = self.configuration
        out = {}
        R = conf.get_transform_frame_to_world(self.gaze_body, "body").rotation().as_matrix()
        out["gaze"] = look_error(R, self._targets["gaze"])
        for side, body in self.hands.items():
            p = conf.get_transform_frame_to_world(body, "body").translation()
            out[side] = float(np.linalg.norm(p - self._targets[side]))
        return out

    def targets(self) -> dict[str, np.ndarray]:
        """The last solve's world targets: ``gaze`` (3x3 rotation of the gaze body) and each hand's position."""
        return dict(self._targets)


def look_error(R: np.ndarray, R_target: np.ndarray) -> float:
    """Angle (rad) between the look directions (x axes) of two orientations."""
    return float(np.arccos(np.clip(R[:, 0] @ R_target[:, 0], -1.0, 1.0)))


def _descends(model: mujoco.MjModel, body: int, ancestor: int) -> bool:
    while body > 0:
        if body == ancestor:
            return True
        body = int(model.body_parentid[body])
    return False
