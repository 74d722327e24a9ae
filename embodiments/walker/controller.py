"""The generic walker: physical commands in, joint position targets out, for any biped described by a
:class:`~embodiments.walker.config.WalkerConfig`.

Every tick (``dt``, 100 Hz by default): footstep and ZMP planning (:mod:`embodiments.locomotion.gait`) ->
ZMP preview control of the CoM (:mod:`embodiments.locomotion.preview`) -> the pelvis placed so the planned
configuration's CoM (Pinocchio, :mod:`embodiments.walker.kinematics`) sits on the planned CoM, moved by
feedback on the measured CoM -> upper-body joints from the head channels and behavior clips -> leg joints
from mink's differential IK onto the planned soles (:mod:`embodiments.walker.whole_body_ik`) -> ankle
feedback from the measured trunk attitude on the stance feet -> PD position targets for MuJoCo's actuators.
The plan is moved onto the measured feet at every landing (:mod:`embodiments.locomotion.anchor`).
Nothing moves the base but the legs.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping

import mujoco
import numpy as np

from embodiments.behavior_player import ClipPlayer
from embodiments.locomotion.anchor import move_plan
from embodiments.locomotion.com_feedback import CoMFeedback
from embodiments.locomotion.frames import mean_yaw, quat_of, rot, se2_mid, yaw_of_matrix
from embodiments.locomotion.gait import OTHER, GaitPlanner, StepCommand
from embodiments.locomotion.preview import PreviewController, preview_gains
from embodiments.retarget import TaskRetargeter
from embodiments.robot_data import urdf_path
from embodiments.task_space import Stepping, TaskFrame
from embodiments.walker.config import WalkerConfig, WalkRanges
from embodiments.walker.kinematics import Kinematics
from embodiments.walker.whole_body_ik import SoleIK

SIDES = ("left", "right")


def sole_site(side: str) -> str:
    return f"{side}_sole"


def add_soles(spec: mujoco.MjSpec, config: WalkerConfig, thickness: float = 0.01) -> None:
    """Give each foot its sole: the ``{left,right}_sole`` site at the sole's centre (foot axes), which the IK
    and the anchoring use, and a box of the sole's rectangle (``thickness`` m, its bottom face on the sole
    plane) as the foot's only floor contact; the foot body's own collision geoms are switched off (a URDF's
    foot meshes or contact points are rarely a flat sole: G1's four 5 mm spheres let the stance foot spin
    about its vertical axis)."""
    for side, sole in zip(SIDES, config.soles):
        body = spec.body(sole.body)
        for g in spec.geoms:
            if g.parent.name == sole.body:
                g.contype, g.conaffinity = 0, 0
        body.add_site(name=sole_site(side), pos=list(sole.center), size=[sole.half_length, sole.half_width, 0.002],
                      type=mujoco.mjtGeom.mjGEOM_BOX, group=4)
        cx, cy, cz = sole.center
        body.add_geom(name=f"{side}_sole", type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=[sole.half_length, sole.half_width, 0.5 * thickness],
                      pos=[cx, cy, cz + 0.5 * thickness], contype=1, conaffinity=1, condim=config.sole_condim,
                      friction=[config.sole_friction, 0.02, 0.0001], mass=0.0, group=3, rgba=[0.2, 0.2, 0.2, 1.0])


class WalkerController:
    """Walk/stand controller of a configured biped (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, config: WalkerConfig,
                 clips: Callable[[], ClipPlayer[dict[str, float] | TaskFrame]] | None = None,
                 step_limits: WalkRanges | None = None) -> None:
        """``step_limits``: the walking ranges the robot declares; a behavior's stepping pattern
        (:class:`~embodiments.task_space.Stepping`) is clamped into them (None: not clamped)."""
        self.m = model
        self.cfg = config
        self.step_limits = step_limits
        self.dt = config.dt
        names = tuple(model.joint(model.actuator_trnid[a, 0]).name for a in range(model.nu))
        self.joint_names = names
        self._qadr = np.array([model.joint(n).qposadr[0] for n in names])
        self._vadr = np.array([model.joint(n).dofadr[0] for n in names])
        self._act = np.arange(model.nu)
        self._lo = model.jnt_range[[model.joint(n).id for n in names], 0].copy()
        self._hi = model.jnt_range[[model.joint(n).id for n in names], 1].copy()
        root_joint = model.body(config.pelvis).jntadr[0]
        self._root_q = int(model.jnt_qposadr[root_joint])
        self._root_v = int(model.jnt_dofadr[root_joint])
        self._pelvis = model.body(config.pelvis).id
        self._sites = {s: model.site(sole_site(s)).id for s in SIDES}
        self._sole_geoms = {model.geom(f"{s}_sole").id: s for s in SIDES}
        self._weight = float(model.body_subtreemass[self._pelvis]) * 9.81
        self._index = {n: i for i, n in enumerate(names)}
        for g in config.gaze:
            if g.joint not in self._index:
                raise ValueError(f"gaze joint {g.joint!r} of {g.channel} is not an actuated joint")
        unknown = [n for n in (*config.rest, *config.lock, *config.stand_seed) if n not in self._index]
        if unknown:
            raise ValueError(f"rest/lock/stand_seed joints {unknown} are not actuated joints of the model")
        # the head channels' joints, for head_angles (every control step)
        self._gaze_qadr = {g.channel: (int(self._qadr[self._index[g.joint]]), g.sign) for g in config.gaze}
        self._locked = np.array([self._index[n] for n in config.lock], dtype=int)
        self._ankles = {side: (self._index[s.ankle_pitch], self._index[s.ankle_roll])
                        for side, s in zip(SIDES, config.soles)}
        # ankle stiffness (Nm/rad) of each side's pitch and roll actuators: turns a wanted ankle torque into an angle
        self._ankle_kp = {side: (float(model.actuator_gainprm[model.actuator(s.ankle_pitch).id, 0]),
                                 float(model.actuator_gainprm[model.actuator(s.ankle_roll).id, 0]))
                          for side, s in zip(SIDES, config.soles)}
        self.kin = Kinematics(str(urdf_path(config.robot)), names, self._qadr, self._root_q)
        frozen = list(range(self._root_v, self._root_v + 6)) + [int(self._vadr[i]) for i in self._locked]
        self.ik = SoleIK(model, [sole_site(s) for s in SIDES], frozen, config.dt, config.ik_iterations)
        self.rest = np.zeros(len(names))
        for n, v in config.rest.items():
            self.rest[self._index[n]] = v
        self._stand = self._solve_stand()
        self.com_height = float(self.kin.com(self._stand)[2])
        self.gains = preview_gains(config.dt, self.com_height)
        self.gait = GaitPlanner(config.gait, config.dt, self.gains.horizon)
        self.preview = PreviewController(self.gains, np.zeros(2))
        self.clips = clips() if clips is not None else ClipPlayer({})
        self.retarget = (TaskRetargeter(model, config.gaze_body, config.hands, config.task_joints, dt=config.dt)
                         if config.gaze_body else None)
        self.task_frame: TaskFrame | None = None  # the task-space frame played this tick (for tests, traces)
        self._stepping: Stepping | None = None  # the stepping pattern walked now (a behavior's)
        self._stepping_from = 0  # gait.steps_taken when it began
        self._physical: dict[str, float] = {}
        self._walk = False
        self._upper = np.zeros(len(names))  # slewed gaze + clip offsets of the locked joints
        self._height = 0.0
        self._height_want = 0.0
        self._plan = self._stand.copy()
        self._q_prev: np.ndarray | None = None
        self._com_offset = np.zeros(2)
        self.com_feedback = CoMFeedback(config.dt, config.balance.com_kp, config.balance.com_kd)
        self._stand_ticks = 0
        self.q_target = self._stand[self._qadr].copy()

    # ------------------------------------------------------------------ set-up
    def _sole_transform(self, x: float, y: float, z: float, yaw: float) -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = rot(yaw)
        T[:3, 3] = [x, y, z]
        return T

    def _solve_stand(self) -> np.ndarray:
        """qpos of the robot standing at the origin facing +x: pelvis at ``pelvis_height``, soles flat on the
        floor ``gait.spacing`` apart (solved by the IK from the URDF's zero pose, ``rest`` and ``stand_seed``)."""
        q = self.m.qpos0.copy()
        q[self._root_q:self._root_q + 3] = [0.0, 0.0, self.cfg.pelvis_height]
        q[self._root_q + 3:self._root_q + 7] = [1.0, 0.0, 0.0, 0.0]
        q[self._qadr] = np.clip(self.rest, self._lo, self._hi)
        for n, v in self.cfg.stand_seed.items():
            q[self._qadr[self._index[n]]] = v
        half = 0.5 * self.cfg.gait.spacing
        targets = [self._sole_transform(0.0, half, 0.0, 0.0), self._sole_transform(0.0, -half, 0.0, 0.0)]
        self.ik.set_posture(q)
        for _ in range(4):  # the pelvis over the feet so that the CoM is on their midpoint
            for _ in range(60):
                q = self.ik.solve(q, targets)
            q[self._root_q:self._root_q + 2] -= self.kin.com(q)[:2]
        for _ in range(60):
            q = self.ik.solve(q, targets)
        err = max(self.ik.errors())
        if err > 1e-3:
            raise ValueError(f"{self.cfg.robot.urdf}: the soles cannot reach the floor {half:.3f} m either side of "
                             f"the pelvis at pelvis_height {self.cfg.pelvis_height} m (sole error {err:.3f} m)")
        self.ik.set_posture(q)
        return q

    def standing_qpos(self, center: np.ndarray) -> np.ndarray:
        """Full qpos standing at ground pose ``center`` (x, y, yaw)."""
        x, y, yaw = center
        q = self._stand.copy()
        R = rot(yaw)
        q[self._root_q:self._root_q + 3] = np.array([x, y, 0.0]) + R @ self._stand[self._root_q:self._root_q + 3]
        q[self._root_q + 3:self._root_q + 7] = quat_of(R)
        return q

    def reset(self, data: mujoco.MjData, center: np.ndarray) -> None:
        q = self.standing_qpos(np.asarray(center, dtype=np.float64))
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(self.m, data)
        self.gait.reset(np.asarray(center, dtype=np.float64))
        self._plan = q.copy()
        self._com_offset = self.kin.com(q)[:2] - q[self._root_q:self._root_q + 2]
        self.preview.reset(self.gait.midpoint_zmp())
        self.clips.stop()
        self._stepping = None
        self._physical = {}
        self._walk = False
        self._upper[:] = 0
        self._height = self._height_want = 0.0
        self.q_target = q[self._qadr].copy()
        self._q_prev = self.q_target.copy()
        self.com_feedback.reset()
        self._stand_ticks = 0
        data.ctrl[self._act] = self.q_target

    # ------------------------------------------------------------------ MotionController
    def command(self, mode: str, physical: Mapping[str, float]) -> None:
        self._walk = mode == "walk"
        self._physical = dict(physical)

    def start_behavior(self, name: str) -> bool:
        return self.clips.start(name)

    @property
    def behavior(self) -> str | None:
        return self.clips.name

    @property
    def mode(self) -> str:
        return "walk" if self.gait.walking else "stand"

    def _p(self, channel: str) -> float:
        return float(self._physical.get(channel, 0.0))

    # ------------------------------------------------------------------ the tick
    def update(self, data: mujoco.MjData) -> None:
        cfg = self.cfg
        raw, weight = self.clips.frame(cfg.dt)
        task = raw.scaled(weight) if isinstance(raw, TaskFrame) else None
        offsets = {k: weight * v for k, v in raw.items()} if raw is not None and task is None else {}
        self.task_frame = task
        stepping = self._stepping_now(task.step if task is not None else None)
        if stepping is None:
            self.gait.set_command(StepCommand(self._p("walk.vx"), self._p("walk.vy"), self._p("walk.yaw_rate"),
                                              self._p("gait.energy")), self._walk)
        else:  # a behavior that steps: its pattern, within the declared ranges, for as long as it plays
            self.gait.set_command(self._stepping_command(stepping), True)
            if self.gait.step is not None:
                self.gait.step.height = stepping.swing_height(cfg.gait)
        steps_before = self.gait.steps_taken
        feet = self.gait.update()
        if self.gait.steps_taken != steps_before:
            self._reanchor_landing(data)
            feet = self.gait.targets()
        elif self.gait.step is None and not self.gait.walking:
            self._stand_ticks += 1
            if self._stand_ticks * cfg.dt >= cfg.balance.stand_reanchor_period:
                self._stand_ticks = 0
                self._reanchor_stand(data)
                feet = self.gait.targets()
        if self.gait.step is not None:
            self._stand_ticks = 0
        com_xy = self.preview.step(self.gait.zmp_preview())

        standing = not self.gait.walking and self.gait.step is None
        lo, hi = cfg.height_range
        crouch = task.crouch if task is not None else 0.0
        self._height_want += ((np.clip(self._p("head.height") - crouch, lo, hi) if standing else 0.0)
                              - self._height_want) * min(1.0, cfg.dt / 0.05)
        self._height += float(np.clip(self._height_want - self._height, -0.08 * cfg.dt, 0.08 * cfg.dt))

        yaw = mean_yaw(feet.left[3], feet.right[3])
        R = rot(yaw)
        q = self._plan
        pelvis = np.empty(3)
        pelvis[:2] = com_xy - self._com_offset + self._com_feedback(data, com_xy)
        pelvis[2] = cfg.pelvis_height + self._height
        q[self._root_q:self._root_q + 3] = pelvis
        q[self._root_q + 3:self._root_q + 7] = quat_of(R)
        upper = self._qadr[self._locked]
        before = q[upper].copy()
        q[upper] = self._upper_targets(offsets, standing, task.lean if task else 0.0)[self._locked]
        if task is not None and self.retarget is not None:
            q = self.retarget.solve(q, task, yaw)
            # the retargeted upper body moves no faster than 2.5 rad/s a joint (followed directly, G1's cower
            # threw its arms up and its trunk forward at once and tipped it over backward)
            step = 2.5 * cfg.dt
            q[upper] = before + np.clip(q[upper] - before, -step, step)
        targets = [self._sole_transform(*feet.left), self._sole_transform(*feet.right)]
        q = self._plan = self.ik.solve(q, targets)
        self._com_offset = self.kin.com(q)[:2] - pelvis[:2]

        joints = q[self._qadr].copy()
        self._balance(data, R, feet.support, joints)
        joints = np.clip(joints, self._lo, self._hi)
        qdot = (joints - self._q_prev) / cfg.dt if self._q_prev is not None else np.zeros_like(joints)
        self._q_prev = joints.copy()
        self.q_target = joints
        lead = cfg.balance.velocity_lead if not standing else 0.0
        data.ctrl[self._act] = np.clip(joints + lead * qdot, self._lo, self._hi)

    def _stepping_now(self, asked: Stepping | None) -> Stepping | None:
        """The stepping pattern to walk with this tick: the behavior's, or, after it ended, the last one
        until ``behavior_min_steps`` steps have been taken since it began."""
        if asked is not None:
            if self._stepping is None:
                self._stepping_from = self.gait.steps_taken
            self._stepping = asked
        elif self._stepping is not None and not (
                self.gait.walking and self.gait.steps_taken - self._stepping_from < self.cfg.behavior_min_steps):
            self._stepping = None
        return self._stepping

    def _stepping_command(self, s: Stepping) -> StepCommand:
        lim = self.step_limits
        if lim is None:
            return StepCommand(s.vx, s.vy, s.yaw_rate, s.energy)
        return StepCommand(float(np.clip(s.vx, *lim.vx)), float(np.clip(s.vy, *lim.vy)),
                           float(np.clip(s.yaw_rate, *lim.yaw_rate)), s.energy)

    def _upper_targets(self, offsets: Mapping[str, float], standing: bool, lean: float = 0.0) -> np.ndarray:
        """Locked joints: rest + head channels (the torso ones only in stand, plus a task-space ``lean``) +
        clip offsets, within each gaze joint's limit, slewed."""
        want = self.rest.copy()
        for n, v in offsets.items():
            if n in self._index:
                want[self._index[n]] += v
        for g in self.cfg.gaze:
            if g.channel.startswith("torso.") and not standing:
                continue
            i = self._index[g.joint]
            extra = lean if g.channel == "torso.pitch" else 0.0
            want[i] = np.clip(want[i] + g.sign * (self._p(g.channel) + extra), *g.limit)
        step = self.cfg.upper_slew * self.cfg.dt  # rad per tick: a 50 Hz command does not hammer the upper body
        self._upper += np.clip(want - self.rest - self._upper, -step, step)
        return self.rest + self._upper

    def _com_feedback(self, data: mujoco.MjData, com_ref: np.ndarray) -> np.ndarray:
        """Pelvis shift (m) from the measured CoM's position and velocity error against the plan."""
        return self.com_feedback(data.subtree_com[self._pelvis], com_ref, self.preview.state[1])

    def foot_loads(self, data: mujoco.MjData) -> dict[str, float]:
        """Normal force (N) the floor puts on each sole now."""
        out = dict.fromkeys(SIDES, 0.0)
        force = np.zeros(6)
        for i in range(data.ncon):
            con = data.contact[i]
            side = self._sole_geoms.get(con.geom1) or self._sole_geoms.get(con.geom2)
            if side is not None:
                mujoco.mj_contactForce(self.m, data, i, force)
                out[side] += float(force[0])
        return out

    def _balance(self, data: mujoco.MjData, R_ref: np.ndarray, support: str, joints: np.ndarray) -> None:
        """Ankle offsets from the measured trunk attitude (ankle strategy), on the planned stance feet, each
        weighted by the share of the body's weight it carries now: a foot the plan puts down but that has
        not landed yet is not tilted (it would land on a corner and spin)."""
        b = self.cfg.balance
        E = R_ref.T @ data.xmat[self._pelvis].reshape(3, 3)
        err_pitch = float(np.arctan2(E[0, 2], E[2, 2]))
        err_roll = float(np.arctan2(-E[1, 2], E[2, 2]))
        # DCM error in the heading frame: the ZMP should move toward it by dcm_gain times it
        omega = np.sqrt(9.81 / self.com_height)
        xi = data.subtree_com[self._pelvis][:2] + self.com_feedback.velocity / omega
        xi_ref = self.preview.state[0] + self.preview.state[1] / omega
        dx, dy = R_ref[:2, :2].T @ (xi - xi_ref)
        loads = self.foot_loads(data)
        total = max(1.0, loads["left"] + loads["right"])
        for side in SIDES:
            if support in ("double", side):
                share = min(1.0, loads[side] / (0.5 * self._weight)) if support == "double" else \
                    min(1.0, loads[side] / self._weight)
                pitch, roll = self._ankles[side]
                kp_pitch, kp_roll = self._ankle_kp[side]
                # the torque that moves this foot's part of the ZMP by dcm_gain * error, as an angle offset
                tau = b.dcm_gain * loads[side] * (loads[side] / total)
                joints[pitch] += b.attitude_gain * share * err_pitch + tau * dx / kp_pitch
                joints[roll] += b.attitude_gain * share * err_roll - tau * dy / kp_roll

    def _measured_feet(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        out = {}
        for side, site in self._sites.items():
            p = data.site_xpos[site]
            out[side] = np.array([p[0], p[1], yaw_of_matrix(data.site_xmat[site].reshape(3, 3))])
        return out

    def _reanchor_landing(self, data: mujoco.MjData) -> None:
        g = self.gait
        anchor = "left" if g.step is None else OTHER[g.step.stance]
        b = self.cfg.balance
        move_plan(g, self.preview, g.feet[anchor], self._measured_feet(data)[anchor], b.reanchor_max,
                  b.reanchor_max_yaw)

    def _reanchor_stand(self, data: mujoco.MjData) -> None:
        g = self.gait
        m = self._measured_feet(data)
        b = self.cfg.balance
        move_plan(g, self.preview, se2_mid(g.feet["left"], g.feet["right"]), se2_mid(m["left"], m["right"]),
                  b.reanchor_max, b.reanchor_max_yaw)

    # ------------------------------------------------------------------ measurements
    def head_angles(self, data: mujoco.MjData) -> tuple[float, float]:
        """Measured (yaw, pitch) of the head channels' joints (rad; + left, + down)."""
        out = []
        for channel in ("head.yaw", "head.pitch"):
            adr, sign = self._gaze_qadr.get(channel, (None, 0.0))
            out.append(sign * float(data.qpos[adr]) if adr is not None else 0.0)
        return out[0], out[1]

    def fallen(self, data: mujoco.MjData) -> bool:
        z = data.qpos[self._root_q + 2]
        up = data.xmat[self._pelvis].reshape(3, 3)[2, 2]
        return bool(z < self.cfg.fall_height or up < np.cos(self.cfg.fall_tilt))
