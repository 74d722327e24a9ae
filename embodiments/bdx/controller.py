"""The biped's motion controller: physical commands in, joint position targets out, at 100 Hz.

Pipeline every tick: footstep/ZMP planning (:mod:`embodiments.locomotion.gait`) -> ZMP preview control of
the CoM (:mod:`embodiments.locomotion.preview`) -> pelvis placed so the *model's* CoM (computed with MuJoCo
kinematics on the full body) sits on the planned CoM -> closed-form leg IK -> neck targets from the head
commands and clips -> balance feedback from the measured torso attitude and CoM on the stance ankles ->
PD position targets for MuJoCo's actuators. Nothing moves the base but the legs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import mujoco
import numpy as np

from embodiments.bdx.clips import ClipFrame, player
from embodiments.bdx.model import (
    ANKLE_HEIGHT,
    HIP_DROP,
    HIP_Y,
    LEG_JOINTS,
    NECK_JOINTS,
    SHANK,
    SIDES,
    THIGH,
    joint_names,
    joint_range,
)
from embodiments.locomotion.anchor import move_plan
from embodiments.locomotion.com_feedback import CoMFeedback
from embodiments.locomotion.frames import mean_yaw, quat_of, rot, se2_mid, yaw_of_matrix
from embodiments.locomotion.gait import OTHER, GaitConfig, GaitPlanner, StepCommand
from embodiments.locomotion.leg_ik import solve_leg
from embodiments.locomotion.preview import GRAVITY, PreviewController, preview_gains
from embodiments.retarget import TaskRetargeter
from embodiments.task_space import TaskFrame


@dataclass(frozen=True)
class PhysicalCommand:
    """What the controller is asked to do, in physical units (robot-heading frame)."""

    walk: bool = False
    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    energy: float = 0.0
    head_pitch: float = 0.0
    head_yaw: float = 0.0
    head_roll: float = 0.0
    head_height: float = 0.0
    torso_pitch: float = 0.0
    torso_roll: float = 0.0


@dataclass(frozen=True)
class ControllerConfig:
    """Settings of the biped controller (SI units).

    Attributes:
        dt: controller period (s).
        knee: knee angle of the walking crouch (rad); sets the pelvis height.
        neck_rest: forward lean of the neck at rest (rad).
        velocity_lead: while stepping, joint targets lead the IK solution by this much of its velocity (s).
        min_knee: the leg IK keeps the knee above this (rad).
        attitude_gain: stance-ankle offset per rad of torso attitude error (ankle strategy).
        com_kp, com_kd: pelvis shift per metre of measured CoM error and per m/s of its velocity error.
        height_range: stand-mode pelvis height offsets head.height may ask for (m).
        posture_smoothing: time constant (s) of the low-pass on the stand-mode torso pitch, roll and height
            targets (before their slew limit).
        step_gain, step_adjust_until, step_adjust_max: capture-point landing adjustment (off by default:
            gains 0.3-1.0 added falls on the random sequences).
        rigid_reanchor, reanchor_max, reanchor_max_yaw: move the plan rigidly onto the measured stance foot at
            each landing, by at most ``reanchor_max`` metres and ``reanchor_max_yaw`` radians (a larger drift is
            taken up over the following anchors).
        stand_reanchor_period: while standing with both feet planted, move the plan onto the measured feet
            (their midpoint and mean yaw) every this many seconds. Posture changes in stand (squatting for
            head height, leaning, clips) make the soles creep a few mm/s; without this the CoM target stays
            where the feet were and, after half a minute of standing, sits at the edge of the support.
        walking_clip_body: share of a clip's torso motion kept while walking.
        walk_neck_lower: extra neck lean (rad) head.height may ask for while walking.
        gait: footstep and timing settings.
    """

    dt: float = 0.01
    knee: float = 0.77
    neck_rest: float = 0.45
    velocity_lead: float = 0.02
    min_knee: float = 0.2
    attitude_gain: float = 1.2
    com_kp: float = 0.5
    com_kd: float = 0.05
    height_range: tuple[float, float] = (-0.06, 0.01)
    posture_smoothing: float = 0.05
    step_gain: float = 0.0
    step_adjust_until: float = 0.6
    step_adjust_max: float = 0.06
    rigid_reanchor: bool = True
    reanchor_max: float = 0.05
    reanchor_max_yaw: float = 0.15
    stand_reanchor_period: float = 0.5
    walking_clip_body: float = 0.33
    walk_neck_lower: float = 0.35
    gait: GaitConfig = field(default_factory=GaitConfig)


class BipedController:
    """Walk/stand controller of the BDX-like biped (see the module docstring)."""

    def __init__(self, model: mujoco.MjModel, config: ControllerConfig = ControllerConfig()) -> None:
        self.m = model
        self.cfg = config
        self._kin = mujoco.MjData(model)  # kinematics-only scratch data for CoM
        self._root_q = model.joint("root").qposadr[0]
        self._root_v = model.joint("root").dofadr[0]
        self._torso = model.body("torso").id
        self._foot_bodies = {s: model.body(f"{s}_foot").id for s in SIDES}
        names = joint_names()
        self.joint_names = names
        self._qadr = np.array([model.joint(n).qposadr[0] for n in names])
        self._vadr = np.array([model.joint(n).dofadr[0] for n in names])
        self._act = np.array([model.actuator(n).id for n in names])
        lo = np.array([joint_range(n)[0] for n in names])
        hi = np.array([joint_range(n)[1] for n in names])
        self._lo, self._hi = lo, hi
        self.mass = float(model.body_subtreemass[self._torso])
        leg = np.sqrt(THIGH**2 + SHANK**2 + 2 * THIGH * SHANK * np.cos(config.knee))
        self.pelvis_height = ANKLE_HEIGHT + leg + HIP_DROP
        self.com_height = self._nominal_com_height()
        self.gains = preview_gains(config.dt, self.com_height)
        self.gait = GaitPlanner(config.gait, config.dt, self.gains.horizon)
        self.clips = player()
        # task-space behaviors (embodiments.task_space) turn the head through the four neck joints; bdx has no hands
        self.retarget = TaskRetargeter(model, "head", {}, NECK_JOINTS, dt=config.dt)
        self.task_frame: TaskFrame | None = None
        self.cmd = PhysicalCommand()
        self._posture = np.zeros(3)  # torso pitch, roll and height offset in stand: smoothed, then slewed
        self._posture_want = np.zeros(3)  # the same after the low-pass, before the slew limit
        self._q_prev: np.ndarray | None = None
        self._com_offset = np.zeros(2)
        self.com_feedback = CoMFeedback(config.dt, config.com_kp, config.com_kd)
        self._stand_ticks = 0
        self.preview = PreviewController(self.gains, np.zeros(2))
        self.q_target = np.zeros(len(names))

    # ------------------------------------------------------------------ set-up
    def _nominal_com_height(self) -> float:
        q = self.standing_qpos(np.zeros(3))
        self._kin.qpos[:] = q
        mujoco.mj_kinematics(self.m, self._kin)
        mujoco.mj_comPos(self.m, self._kin)
        return float(self._kin.subtree_com[self._torso][2])

    def standing_qpos(self, center: np.ndarray) -> np.ndarray:
        """Full qpos of the robot standing in its crouch at ground pose ``center`` (x, y, yaw)."""
        q = np.zeros(self.m.nq)
        q[:] = self.m.qpos0
        x, y, yaw = center
        q[self._root_q:self._root_q + 3] = [x, y, self.pelvis_height]
        q[self._root_q + 3:self._root_q + 7] = [np.cos(yaw / 2), 0, 0, np.sin(yaw / 2)]
        R = rot(yaw)
        for side, sign in (("left", 1.0), ("right", -1.0)):
            hip = np.array([x, y, self.pelvis_height]) + R @ np.array([0, sign * HIP_Y, -HIP_DROP])
            ankle = np.array([x, y, ANKLE_HEIGHT]) + R @ np.array([0, sign * 0.5 * self.cfg.gait.spacing, 0])
            sol = solve_leg(hip, R, ankle, R, THIGH, SHANK, self.cfg.min_knee)
            for j, v in zip(LEG_JOINTS, sol.q):
                q[self.m.joint(f"{side}_{j}").qposadr[0]] = v
        q[self.m.joint("neck_pitch").qposadr[0]] = self.cfg.neck_rest
        q[self.m.joint("head_pitch").qposadr[0]] = -self.cfg.neck_rest
        return q

    def reset(self, data: mujoco.MjData, center: np.ndarray) -> None:
        """Put the robot standing at ``center`` and the controller in stand mode."""
        q = self.standing_qpos(center)
        data.qpos[:] = q
        data.qvel[:] = 0
        mujoco.mj_forward(self.m, data)
        self.gait.reset(np.asarray(center, dtype=np.float64))
        com = self._com_of(q)
        # pelvis -> CoM offset in the ground plane
        self._com_offset = com[:2] - q[self._root_q:self._root_q + 2]
        self.preview.reset(self.gait.midpoint_zmp())
        self.clips.stop()
        self.cmd = PhysicalCommand()
        self._posture[:] = 0
        self._posture_want[:] = 0
        self.q_target = q[self._qadr].copy()
        self._q_prev = self.q_target.copy()
        self.com_feedback.reset()
        self._stand_ticks = 0
        data.ctrl[self._act] = self.q_target

    def _com_of(self, qpos: np.ndarray) -> np.ndarray:
        self._kin.qpos[:] = qpos
        mujoco.mj_kinematics(self.m, self._kin)
        mujoco.mj_comPos(self.m, self._kin)
        return self._kin.subtree_com[self._torso].copy()

    # ------------------------------------------------------------------ commands
    @property
    def dt(self) -> float:
        return self.cfg.dt

    def set_command(self, cmd: PhysicalCommand) -> None:
        self.cmd = cmd

    def command_from(self, mode: str, physical: Mapping[str, float]) -> None:
        """The adapter's entry point: interface mode and physical targets keyed by channel name."""
        p = physical
        self.cmd = PhysicalCommand(
            walk=mode == "walk", vx=p["walk.vx"], vy=p["walk.vy"], yaw_rate=p["walk.yaw_rate"],
            energy=p["gait.energy"], head_pitch=p["head.pitch"], head_yaw=p["head.yaw"], head_roll=p["head.roll"],
            head_height=p["head.height"], torso_pitch=p["torso.pitch"], torso_roll=p["torso.roll"],
        )

    def start_behavior(self, name: str) -> bool:
        return self.clips.start(name)

    @property
    def behavior(self) -> str | None:
        return self.clips.name

    @property
    def mode(self) -> str:
        return "walk" if self.gait.walking else "stand"

    # ------------------------------------------------------------------ the tick
    def update(self, data: mujoco.MjData) -> None:
        cfg = self.cfg
        cmd = self.cmd
        raw, weight = self.clips.frame(cfg.dt)
        task = raw.scaled(weight) if isinstance(raw, TaskFrame) else None
        self.task_frame = task
        if task is not None:  # a task-space behavior: lean, crouch and stepping through the legs, the gaze by
            # the retargeter
            s = task.step
            clip = ClipFrame(torso_pitch=task.lean, height=-task.crouch,
                             step=None if s is None else (s.vx, s.vy, s.yaw_rate, s.energy),
                             swing_height=None if s is None else s.swing_height(cfg.gait))
        else:
            clip = raw.scaled(weight) if raw is not None else ClipFrame()
        walk = cmd.walk
        step_cmd = StepCommand(cmd.vx, cmd.vy, cmd.yaw_rate, cmd.energy)
        if clip.step is not None:
            walk = True
            step_cmd = StepCommand(*clip.step)
        self.gait.set_command(step_cmd, walk)
        if clip.swing_height is not None and self.gait.step is not None:
            self.gait.step.height = clip.swing_height
        steps_before = self.gait.steps_taken
        feet = self.gait.update()
        if cfg.rigid_reanchor and self.gait.steps_taken != steps_before:
            self._reanchor_rigid(data)
            feet = self.gait.targets()
        elif cfg.rigid_reanchor and self.gait.step is None and not self.gait.walking:
            self._stand_ticks += 1
            if self._stand_ticks * cfg.dt >= cfg.stand_reanchor_period:
                self._stand_ticks = 0
                self._reanchor_stand(data)
                feet = self.gait.targets()
        if self.gait.step is not None:
            self._stand_ticks = 0
        self._adjust_landing(data, feet)
        com_xy = self.preview.step(self.gait.zmp_preview())

        # posture: torso lean and height only in stand (slewed), plus clip offsets
        standing = not self.gait.walking
        lo, hi = cfg.height_range
        want = np.array([
            cmd.torso_pitch if standing else 0.0,
            cmd.torso_roll if standing else 0.0,
            np.clip(cmd.head_height, lo, hi) if standing else 0.0,
        ])
        # while stepping, clips move the torso a third as much: the head carries the expression
        body = 1.0 if standing else cfg.walking_clip_body
        # a clip's body motion goes through the same smoothing and slew as the posture: the body may not sink
        # faster than it falls (jump's crouch, followed directly, lifted both feet off the floor for 0.12 s),
        # nor rock faster than the soles hold (wiggle's 4 Hz torso roll slid them)
        want += body * np.array([clip.torso_pitch, clip.torso_roll, clip.height])
        # commands arrive at 50 Hz, this runs at 100 Hz: followed directly, the body would move in a staircase
        # (a jump every other tick), and the stiff legs hammer the soles loose at 50 Hz (a full-range squat
        # slid the feet 2 cm in 20 s); a first-order low-pass spreads each step before the slew limit
        self._posture_want += (want - self._posture_want) * min(1.0, cfg.dt / cfg.posture_smoothing)
        # slew: 0.3 rad/s of torso pitch and roll, 8 cm/s of height (at 0.5 rad/s and 15 cm/s a 5-minute stand
        # of squats, leaning and clips slid the feet 12-14 mm; at these rates 3-5 mm)
        step = np.array([0.3, 0.3, 0.08]) * cfg.dt
        self._posture += np.clip(self._posture_want - self._posture, -step, step)
        pitch, roll, height = self._posture

        yaw = mean_yaw(feet.left[3], feet.right[3])
        R = rot(yaw, pitch, roll)
        z = self.pelvis_height + height
        q = np.zeros(len(self.joint_names))
        q[12:] = self._neck(cmd, clip, standing)
        # pelvis so the model's CoM sits on the planned CoM (offset from the last tick's posture), moved by
        # the feedback on the measured CoM
        pelvis = np.empty(3)
        pelvis[:2] = com_xy - self._com_offset + self._com_feedback(data, com_xy)
        pelvis[2] = z
        q[:12] = self._legs(pelvis, R, feet)
        qfull = self._kin.qpos
        qfull[self._root_q:self._root_q + 3] = pelvis
        qfull[self._root_q + 3:self._root_q + 7] = quat_of(R)
        qfull[self._qadr] = q
        if task is not None:
            qfull[:] = self.retarget.solve(qfull, task, yaw)
            q[12:] = qfull[self._qadr[12:]]
        self._com_offset = self._com_of(qfull)[:2] - pelvis[:2]

        q[:12] += self._balance(data, R, feet)
        q = np.clip(q, self._lo, self._hi)
        qdot = (q - self._q_prev) / cfg.dt if self._q_prev is not None else np.zeros_like(q)
        self._q_prev = q.copy()
        self.q_target = q
        # the lead helps the swing leg keep up; in stand it only amplifies the tick-to-tick jitter of the
        # targets, which shakes the soles loose (a full-range squat slid the feet 0.2 m in 20 s with it)
        lead = cfg.velocity_lead if (self.gait.walking or self.gait.step is not None) else 0.0
        data.ctrl[self._act] = np.clip(q + lead * qdot, self._lo, self._hi)

    def _com_feedback(self, data: mujoco.MjData, com_ref: np.ndarray) -> np.ndarray:
        """Pelvis shift (m) from the measured CoM's position and velocity error against the plan."""
        return self.com_feedback(data.subtree_com[self._torso], com_ref, self.preview.state[1])

    def _adjust_landing(self, data: mujoco.MjData, feet) -> None:
        """Capture-point stepping: move the swing foot's landing by the error of the measured divergent
        component of motion (DCM) against the plan, during the first part of the swing."""
        g = self.gait
        k = self.cfg.step_gain
        if k <= 0 or g.step is None or feet.support == "double" or feet.phase > self.cfg.step_adjust_until:
            return
        omega = np.sqrt(GRAVITY / self.com_height)
        com_m = data.subtree_com[self._torso][:2]
        xi_m = com_m + self.com_feedback.velocity / omega
        xi_p = self.preview.state[0] + self.preview.state[1] / omega
        err = np.clip(k * (xi_m - xi_p), -self.cfg.step_adjust_max, self.cfg.step_adjust_max)
        nominal = g.step.nominal_to
        target = nominal.copy()
        target[:2] += err
        # keep the feet from crossing: the swing foot stays on its side of the stance foot
        stance = g.feet[g.step.stance]
        sign = 1.0 if g.step.stance == "right" else -1.0
        c, s = np.cos(stance[2]), np.sin(stance[2])
        lateral = -s * (target[0] - stance[0]) + c * (target[1] - stance[1])
        min_gap = 0.105
        if sign * lateral < min_gap:
            shift = (min_gap - sign * lateral) * sign
            target[0] += -s * shift
            target[1] += c * shift
        g.step.swing_to = target
        g.replanned()

    def _reanchor_rigid(self, data: mujoco.MjData) -> None:
        """At a landing, move the plan rigidly so the foot that carried the last single support sits where
        it really is; the CoM plan moves with it. Only the plan's drift from the world is corrected: the
        geometry between feet, CoM and ZMP stays as planned."""
        g = self.gait
        # the foot that carried the last single support (after a stop both are planted: take the left)
        anchor = "left" if g.step is None else OTHER[g.step.stance]
        self._move_plan(g.feet[anchor], self._measured_feet(data)[anchor])

    def _reanchor_stand(self, data: mujoco.MjData) -> None:
        """While standing, move the plan rigidly so the planned feet's midpoint and mean yaw sit on the
        measured ones (both feet carry the robot: neither is the better anchor)."""
        g = self.gait
        measured = self._measured_feet(data)
        self._move_plan(se2_mid(g.feet["left"], g.feet["right"]), se2_mid(measured["left"], measured["right"]))

    def _move_plan(self, planned: np.ndarray, measured: np.ndarray) -> None:
        """Move gait plan and CoM preview rigidly toward the measured pose (:func:`move_plan`)."""
        move_plan(self.gait, self.preview, planned, measured, self.cfg.reanchor_max, self.cfg.reanchor_max_yaw)

    def _measured_feet(self, data: mujoco.MjData) -> dict[str, np.ndarray]:
        out = {}
        for side, body in self._foot_bodies.items():
            R = data.xmat[body].reshape(3, 3)
            p = data.xpos[body]
            out[side] = np.array([p[0], p[1], yaw_of_matrix(R)])
        return out

    def _legs(self, pelvis: np.ndarray, R: np.ndarray, feet) -> np.ndarray:
        """Leg joint angles (left then right) for the pelvis pose and the feet targets."""
        out = np.zeros(12)
        for k, (side, sign) in enumerate((("left", 1.0), ("right", -1.0))):
            f = feet.left if side == "left" else feet.right
            hip = pelvis + R @ np.array([0.0, sign * HIP_Y, -HIP_DROP])
            ankle = np.array([f[0], f[1], f[2] + ANKLE_HEIGHT])
            sol = solve_leg(hip, R, ankle, rot(f[3]), THIGH, SHANK, self.cfg.min_knee)
            out[6 * k:6 * k + 6] = sol.q
        return out

    def _neck(self, cmd: PhysicalCommand, clip: ClipFrame, standing: bool) -> np.ndarray:
        cfg = self.cfg
        # head.height in walk mode moves the neck only: lowering tilts it forward, raising toward upright
        lowering = min(0.0, cmd.head_height) if not standing else 0.0
        raising = max(0.0, cmd.head_height) if not standing else 0.0
        neck = cfg.neck_rest + min(cfg.walk_neck_lower, 8.0 * (-lowering)) - min(cfg.neck_rest, 10.0 * raising) \
            + clip.neck_pitch
        head_pitch_total = cmd.head_pitch + clip.head_pitch
        return np.array([neck, head_pitch_total - neck, cmd.head_yaw + clip.head_yaw, cmd.head_roll + clip.head_roll])

    def _balance(self, data: mujoco.MjData, R_ref: np.ndarray, feet) -> np.ndarray:
        """Ankle offsets from the measured torso attitude (ankle strategy) on the feet in contact."""
        out = np.zeros(12)
        R_meas = data.xmat[self._torso].reshape(3, 3)
        # tilt error in the pelvis-yaw frame: rotation from reference to measured
        E = R_ref.T @ R_meas
        err_pitch = float(np.arctan2(E[0, 2], E[2, 2]))
        err_roll = float(np.arctan2(-E[1, 2], E[2, 2]))
        k = self.cfg.attitude_gain
        for i, side in enumerate(("left", "right")):
            if feet.support not in ("double", side):
                continue
            out[6 * i + 4] += k * err_pitch
            out[6 * i + 5] += k * err_roll
        return out

    # ------------------------------------------------------------------ measurements
    def head_angles(self, data: mujoco.MjData) -> tuple[float, float]:
        """Measured head (yaw, pitch) relative to the torso, rad (+ left, + down)."""
        q = data.qpos[self._qadr[12:]]
        return float(q[2]), float(q[0] + q[1])

    def fallen(self, data: mujoco.MjData) -> bool:
        z = data.qpos[self._root_q + 2]
        up = data.xmat[self._torso].reshape(3, 3)[2, 2]
        return bool(z < 0.22 or up < np.cos(0.8))
