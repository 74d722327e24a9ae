"""G1 motion controller: Unitree's walking policy on the legs at 50 Hz, PD on the waist and arms.

Walk mode sends the velocity command to the policy (clipped to the ranges it was trained on). This policy
has no standing behaviour: at zero command it marches in place and creeps forward (~0.1 m/s). Stand mode
therefore holds a place: once the robot has slowed down, the pose it reached is the anchor, and the
velocity command is a PD law that brings the measured pelvis back to it (heading frame). G1 marches in
place while standing (declared in its capabilities). The head channels turn the waist (G1 has no
neck); behaviors are arm and waist clips layered over the policy.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np

from embodiments.g1.clips import player
from embodiments.g1.model import ALL_JOINTS, ARM_JOINTS, LEG_JOINTS, WAIST_JOINTS
from embodiments.g1.policy import G1Policy, observation


@dataclass(frozen=True)
class G1ControllerConfig:
    """Safe waist ranges (rad) the head channels map into, the arms' rest pose, and the stand-mode hold
    (velocity command per metre / rad of error from the anchor, per m/s of velocity, and its limit)."""

    cmd_accel: tuple[float, float, float] = (1.0, 1.0, 2.0)
    waist_rate: float = 0.8  # rad/s: the policy never saw a moving upper body, so the waist moves slowly
    hold_kp: float = 1.0
    hold_kd: float = 0.3
    hold_yaw_kp: float = 1.0
    hold_limit: float = 0.3
    hold_settle_speed: float = 0.12
    hold_settle_time: float = 0.8

    waist_yaw: float = 0.5
    waist_pitch: tuple[float, float] = (-0.06, 0.1)
    waist_roll: float = 0.15
    elbow_rest: float = 0.4
    shoulder_roll_rest: float = 0.15


class G1Controller:
    dt = 0.02

    def __init__(self, model: mujoco.MjModel, policy: G1Policy, config: G1ControllerConfig = G1ControllerConfig()
                 ) -> None:
        self.m = model
        self.policy = policy
        self.cfg = config
        facts = policy.facts
        if tuple(facts.leg_joints) != LEG_JOINTS:
            raise ValueError(f"policy leg joints {facts.leg_joints} differ from the model's {LEG_JOINTS}")
        self.joint_names = ALL_JOINTS
        self._qadr = np.array([model.joint(n).qposadr[0] for n in ALL_JOINTS])
        self._vadr = np.array([model.joint(n).dofadr[0] for n in ALL_JOINTS])
        self._act = np.array([model.actuator(n).id for n in ALL_JOINTS])
        self._root_q = model.joint("root").qposadr[0]
        self._root_v = model.joint("root").dofadr[0]
        self._pelvis = model.body("pelvis").id
        self._torso = model.body("torso_link").id
        # the policy's PD gains on the legs
        for name, kp, kd in zip(LEG_JOINTS, facts.kp, facts.kd):
            a = model.actuator(name).id
            model.actuator_gainprm[a, 0] = kp
            model.actuator_biasprm[a, 1] = -kp
            model.actuator_biasprm[a, 2] = -kd
        self.rest = np.zeros(len(ALL_JOINTS))
        self.rest[:12] = facts.default_angles
        for side, sign in (("left", 1.0), ("right", -1.0)):
            self.rest[ALL_JOINTS.index(f"{side}_elbow_joint")] = config.elbow_rest
            self.rest[ALL_JOINTS.index(f"{side}_shoulder_roll_joint")] = sign * config.shoulder_roll_rest
        self.clips = player()
        self._mode = "stand"
        self._cmd = np.zeros(3)
        self._cmd_out = np.zeros(3)
        self._waist = np.zeros(3)
        self._waist_out = np.zeros(3)
        self._action = np.zeros(12)
        self._t = 0.0
        self._anchor: np.ndarray | None = None
        self._stand_time = 0.0
        self._vel = np.zeros(2)
        self._prev_xy: np.ndarray | None = None

    # MotionController protocol ------------------------------------------------------------------
    def reset(self, data: mujoco.MjData, center: np.ndarray) -> None:
        x, y, yaw = center
        data.qpos[self._root_q:self._root_q + 3] = [x, y, 0.793]
        data.qpos[self._root_q + 3:self._root_q + 7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        data.qpos[self._qadr] = self.rest
        data.qvel[:] = 0
        mujoco.mj_forward(self.m, data)
        # settle onto the floor: lowest foot contact point on z = 0
        low = min(data.geom_xpos[g][2] - self.m.geom_size[g][0] for g in range(self.m.ngeom)
                  if self.m.geom_contype[g] and self.m.geom_bodyid[g] != 0)
        data.qpos[self._root_q + 2] -= low
        mujoco.mj_forward(self.m, data)
        self.policy.reset()
        self.clips.stop()
        self._action[:] = 0
        self._cmd[:] = 0
        self._cmd_out[:] = 0
        self._waist[:] = 0
        self._waist_out[:] = 0
        self._mode = "stand"
        self._t = 0.0
        self._anchor = np.array([x, y, yaw])
        self._vel[:] = 0
        self._prev_xy = None
        data.ctrl[self._act] = self.rest

    def command(self, mode: str, physical: Mapping[str, float]) -> None:
        ranges = self.policy.facts.command_ranges
        if mode == "stand" and self._mode == "walk":
            self._anchor = None  # set once the robot has slowed down (or after hold_settle_time)
            self._stand_time = 0.0
        self._mode = mode
        if mode == "walk":
            self._cmd = np.array([
                np.clip(physical["walk.vx"], *ranges["vx"]),
                np.clip(physical["walk.vy"], *ranges["vy"]),
                np.clip(physical["walk.yaw_rate"], *ranges["yaw_rate"]),
            ])
        else:
            self._cmd = np.zeros(3)
        c = self.cfg
        pitch = physical["head.pitch"] + (physical["torso.pitch"] if mode == "stand" else 0.0)
        roll = physical["head.roll"] + (physical["torso.roll"] if mode == "stand" else 0.0)
        self._waist = np.array([
            np.clip(physical["head.yaw"], -c.waist_yaw, c.waist_yaw),
            np.clip(roll, -c.waist_roll, c.waist_roll),
            np.clip(pitch, *c.waist_pitch),
        ])

    def start_behavior(self, name: str) -> bool:
        return self.clips.start(name)

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def behavior(self) -> str | None:
        return self.clips.name

    def _hold(self, data: mujoco.MjData) -> np.ndarray:
        """Stand mode: velocity command that keeps the pelvis at its anchor (robot-heading frame)."""
        xy = data.qpos[self._root_q:self._root_q + 2].copy()
        w, x, y, z = data.qpos[self._root_q + 3:self._root_q + 7]
        yaw = float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))
        if self._prev_xy is not None:
            self._vel = 0.7 * self._vel + 0.3 * (xy - self._prev_xy) / self.dt
        self._prev_xy = xy
        if self._anchor is None:
            self._stand_time += self.dt
            if self._stand_time < self.cfg.hold_settle_time and np.linalg.norm(self._vel) > self.cfg.hold_settle_speed:
                return np.zeros(3)
            self._anchor = np.array([xy[0], xy[1], yaw])
        c, s = np.cos(yaw), np.sin(yaw)
        R = np.array([[c, s], [-s, c]])  # world -> heading frame
        err = R @ (xy - self._anchor[:2])
        vel = R @ self._vel
        lim = self.cfg.hold_limit
        v = np.clip(-self.cfg.hold_kp * err - self.cfg.hold_kd * vel, -lim, lim)
        dyaw = (yaw - self._anchor[2] + np.pi) % (2 * np.pi) - np.pi
        return np.array([v[0], v[1], float(np.clip(-self.cfg.hold_yaw_kp * dyaw, -lim, lim))])

    def update(self, data: mujoco.MjData) -> None:
        hold = self._hold(data)
        if self._mode == "stand":
            self._cmd = hold
        # the policy's command changes no faster than cmd_accel (m/s^2, m/s^2, rad/s^2): a mode switch
        # to stand would otherwise drop it to zero at once
        step = np.asarray(self.cfg.cmd_accel) * self.dt
        self._cmd_out = self._cmd_out + np.clip(self._cmd - self._cmd_out, -step, step)
        q = data.qpos[self._qadr]
        dq = data.qvel[self._vadr]
        quat = data.qpos[self._root_q + 3:self._root_q + 7]
        ang_vel = data.qvel[self._root_v + 3:self._root_v + 6]
        obs = observation(self.policy.facts, ang_vel, quat, self._cmd_out, q[:12], dq[:12], self._action, self._t)
        self._action = self.policy.act(obs)
        target = self.rest.copy()
        target[:12] = self.policy.facts.default_angles + self.policy.facts.action_scale * self._action
        raw, weight = self.clips.frame(self.dt)
        offsets = {k: weight * v for k, v in raw.items()} if raw is not None else {}
        c = self.cfg
        want = np.clip(self._waist + np.array([offsets.get(j, 0.0) for j in WAIST_JOINTS]),
                       [-c.waist_yaw, -c.waist_roll, c.waist_pitch[0]], [c.waist_yaw, c.waist_roll, c.waist_pitch[1]])
        step = self.cfg.waist_rate * self.dt
        self._waist_out = self._waist_out + np.clip(want - self._waist_out, -step, step)
        target[12:15] = self._waist_out
        for j in ARM_JOINTS:
            if j in offsets:
                target[ALL_JOINTS.index(j)] += offsets[j]
        data.ctrl[self._act] = target
        self._t += self.dt

    def head_angles(self, data: mujoco.MjData) -> tuple[float, float]:
        """The waist stands in for the neck: (waist yaw, waist pitch), rad."""
        q = data.qpos[self._qadr[12:15]]
        return float(q[0]), float(q[2])

    def fallen(self, data: mujoco.MjData) -> bool:
        z = data.qpos[self._root_q + 2]
        up = data.xmat[self._pelvis].reshape(3, 3)[2, 2]
        return bool(z < 0.45 or up < np.cos(0.8))
