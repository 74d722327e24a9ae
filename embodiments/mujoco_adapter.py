"""Generic MuJoCo embodiment: everything an adapter needs except the robot and its controller.

Subclasses provide :meth:`build_spec` (the robot's MjSpec with a free-joint root body), :meth:`make_controller`
and :meth:`capabilities`. This class adds the shared scene, command validation and clamping, the safety
layer, 50 Hz control over a faster physics step, the person, the capture volume, fall detection, the
optional assist wrench, external pushes (:meth:`MujocoEmbodiment.push`), per-episode metrics and offscreen
rendering.
"""

from __future__ import annotations

import time
from abc import abstractmethod
from collections import deque
from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from embodiments.contract import AppliedCommand, Embodiment, EpisodeMetrics, Observation
from embodiments.motion import MotionController
from embodiments.scene import HumanMocap, SceneConfig, build_scene
from interface import (
    NEUTRAL,
    ClampReport,
    CommandFrame,
    InterfaceError,
    SafetyConfig,
    SafetyLayer,
    ValidationError,
    clamp_axes,
    quat_from_yaw,
    yaw_of,
)
from interface.timing import CONTROL_HZ, DT

#: Seconds a command must have held before velocity/head errors count.
SETTLE_VELOCITY = 1.0
SETTLE_HEAD = 0.5


class MujocoEmbodiment(Embodiment):
    """Base class of MuJoCo robot adapters (see module docstring)."""

    #: Body whose pose is the robot's root pose.
    root_body: str = "torso"
    #: Body whose pose is the robot's head pose.
    head_body: str = "head"
    #: Bodies that carry the robot on the floor (its feet), for drift measurements; empty: not declared.
    foot_bodies: tuple[str, ...] = ()

    def __init__(self, scene: SceneConfig | None = None, safety: SafetyConfig | None = None,
                 assist: bool = False, assist_stiffness: float = 0.4) -> None:
        self.scene_config = scene or SceneConfig()
        spec = build_scene(self.build_spec(), self.scene_config)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.controller: MotionController = self.make_controller(self.model)
        self._caps = self.capabilities()
        self.safety = SafetyLayer(safety)
        self.human = HumanMocap(self.model)
        self.assist_enabled = assist
        self.assist_stiffness = assist_stiffness
        self._root = self.model.body(self.root_body).id
        self._head = self.model.body(self.head_body).id
        self._root_qadr = int(self.model.jnt_qposadr[self.model.body_jntadr[self._root]])
        self._foot_ids = np.array([self.model.body(b).id for b in self.foot_bodies], dtype=int)
        self.mass = float(self.model.body_subtreemass[self._root])
        dt = self.model.opt.timestep
        self.substeps = int(round(DT / dt))
        if abs(self.substeps * dt - DT) > 1e-9:
            raise ValueError(f"physics step {dt} s does not divide the {CONTROL_HZ} Hz control period")
        self.ctrl_every = int(round(self.controller.dt / dt))
        if self.ctrl_every < 1 or abs(self.ctrl_every * dt - self.controller.dt) > 1e-9:
            raise ValueError(f"controller period {self.controller.dt} s is not a multiple of the physics step {dt} s")
        self._joint_adr = (
            np.array([self.model.joint(n).qposadr[0] for n in self.controller.joint_names]),
            np.array([self.model.joint(n).dofadr[0] for n in self.controller.joint_names]),
        )
        self._renderer: mujoco.Renderer | None = None
        self.reset(0)

    # ------------------------------------------------------------------ subclass hooks
    @abstractmethod
    def build_spec(self) -> mujoco.MjSpec:
        """The robot alone: a root body with a free joint, actuators, foot collision geometry."""

    @abstractmethod
    def make_controller(self, model: mujoco.MjModel) -> MotionController:
        """The robot's motion controller on the compiled scene model."""

    # ------------------------------------------------------------------ episode
    def reset(self, seed: int = 0, root_pose: np.ndarray | None = None,
              human_pose: np.ndarray | None = None) -> Observation:
        self.rng = np.random.default_rng(seed)
        mujoco.mj_resetData(self.model, self.data)
        if root_pose is None:
            center = np.zeros(3)
        else:
            root_pose = np.asarray(root_pose, dtype=np.float64)
            if root_pose.shape != (7,) or not np.isfinite(root_pose).all():
                raise ValidationError("root_pose", root_pose.tolist(), "expected 7 finite numbers (x, y, z, qw, qx, qy, qz)")
            center = np.array([root_pose[0], root_pose[1], float(yaw_of(root_pose[3:]))])
        self.controller.reset(self.data, center)
        self.safety.reset(0.0)
        self._t0 = self.data.time
        self._steps = 0
        self._pending: AppliedCommand | None = None
        self._last_applied: AppliedCommand | None = None
        self._human_pose: np.ndarray | None = None
        self._last_tracked = np.array([np.nan] * 7)
        self.set_human(human_pose)
        self._wall = 0.0
        self._fall_time: float | None = None
        self._prev_root = self._root_pose()
        self._velocity = np.zeros(3)
        self._window: deque[np.ndarray] = deque(maxlen=CONTROL_HZ)
        self._cmd_since = 0.0
        self._head_since = 0.0
        self._last_cmd_vel = np.zeros(3)
        self._last_cmd_head = np.zeros(2)
        self._vel_err: list[np.ndarray] = []
        self._head_err: list[np.ndarray] = []
        self._assist: list[float] = []
        self._clamped = 0
        self._deadman_steps = 0
        self._push_force = np.zeros(3)
        self._push_left = 0
        mujoco.mj_forward(self.model, self.data)
        return self.observe()

    @property
    def t(self) -> float:
        return float(self.data.time - self._t0)

    @property
    def body_weight(self) -> float:
        """The model's weight, N: the root subtree's mass (the whole robot) times 9.81."""
        return self.mass * 9.81

    def capabilities_report(self) -> list[str]:
        return self._caps.unsupported_report()

    # ------------------------------------------------------------------ commands
    def _to_frame(self, command: Any) -> tuple[CommandFrame, ClampReport]:
        t = self.t
        default_mode = self._last_applied.frame.mode if self._last_applied else "stand"
        if isinstance(command, CommandFrame):
            return command.replace(t=t), ClampReport()
        if isinstance(command, Mapping):
            if "axes" in command or "mode" in command or "behavior" in command:
                unknown = set(command) - {"t", "axes", "mode", "behavior"}
                if unknown:
                    raise ValidationError("command", sorted(unknown), "unknown keys (expected axes, mode, behavior)")
                axes, report = clamp_axes(command.get("axes", {}))
                return CommandFrame(t, axes, command.get("mode", default_mode), command.get("behavior")), report
            axes, report = clamp_axes(command)
            return CommandFrame(t, axes, default_mode, None), report
        axes, report = clamp_axes(command)
        return CommandFrame(t, axes, default_mode, None), report

    def apply(self, command: CommandFrame | Mapping[str, Any] | np.ndarray | None) -> AppliedCommand:
        requested: CommandFrame | None = None
        report = ClampReport()
        if command is not None:
            requested, report = self._to_frame(command)
            if requested.behavior is not None and requested.behavior not in self._caps.behaviors:
                why = self._caps.unsupported_behaviors.get(requested.behavior, "not in its capabilities")
                raise ValidationError("behavior", requested.behavior, f"{self.name} does not play it: {why}")
        frame, status = self.safety.step(self.t, requested)
        physical = self._caps.to_physical(frame.axes)
        ignored = ()
        if requested is not None:
            ignored = tuple(c.channel for c, v, n in zip(self._caps.channels, requested.axes, NEUTRAL)
                            if not c.supported and v != n)
        self.controller.command(frame.mode, physical)
        started, rejected = None, None
        if frame.behavior is not None:
            if self.controller.start_behavior(frame.behavior):
                started = frame.behavior
            else:
                rejected = (frame.behavior, f"clip {self.controller.behavior!r} is still playing")
        applied = AppliedCommand(frame, report, status, physical, ignored, started, rejected)
        self._pending = applied
        self._last_applied = applied
        self._clamped += report.total
        return applied

    # ------------------------------------------------------------------ stepping
    def step(self) -> Observation:
        wall0 = time.perf_counter()
        if self._pending is None:
            self.apply(None)
        applied = self._pending
        assert applied is not None
        self._pending = None
        for i in range(self.substeps):
            if i % self.ctrl_every == 0:
                self.controller.update(self.data)
            if self.assist_enabled:
                self._apply_assist()
            if self._push_left > 0:
                self._push_step()
            else:
                mujoco.mj_step(self.model, self.data)
        self._steps += 1
        self._wall += time.perf_counter() - wall0
        self._measure(applied)
        return self.observe()

    def push(self, force: np.ndarray, seconds: float) -> float:
        """Push the robot: a constant force ``force`` (N, world frame, 3 numbers) on the root body, at that
        body's centre of mass (``data.xfrc_applied``, no torque), for ``round(seconds / timestep)`` physics
        substeps from the next :meth:`step` on; a push that outlasts one control step goes on in the
        following ones, and after its last substep the root's force is what it was before the push.

        The force is added to whatever else writes ``xfrc_applied`` on the root (the assist wrench writes
        its torque part, a test subclass may write a force): those are left as they are. A new push replaces
        one still going on; :meth:`reset` ends it. Returns the seconds it will last (whole substeps).
        """
        f = np.asarray(force, dtype=np.float64)
        if f.shape != (3,) or not np.isfinite(f).all():
            raise ValidationError("force", np.asarray(force).tolist(), "expected 3 finite numbers (N, world frame)")
        if not np.isfinite(seconds) or seconds < 0:
            raise ValidationError("seconds", seconds, "expected a duration >= 0 s")
        n = int(round(float(seconds) / self.model.opt.timestep))
        self._push_force = f.copy()
        self._push_left = n
        return n * float(self.model.opt.timestep)

    def foot_positions(self) -> np.ndarray:
        """World positions (m) of the :attr:`foot_bodies` origins, ``(len(foot_bodies), 3)``."""
        if not self.foot_bodies:
            raise NotImplementedError(f"{self.name} declares no foot_bodies")
        return self.data.xpos[self._foot_ids].copy()

    def _push_step(self) -> None:
        """One physics substep with the push added to the root's applied force, which is restored after."""
        before = self.data.xfrc_applied[self._root, :3].copy()
        self.data.xfrc_applied[self._root, :3] = before + self._push_force
        mujoco.mj_step(self.model, self.data)
        self.data.xfrc_applied[self._root, :3] = before
        self._push_left -= 1

    def _apply_assist(self) -> None:
        """Virtual spring-damper on torso roll and pitch (only with assist on), recorded as a fraction of weight."""
        R = self.data.xmat[self._root].reshape(3, 3)
        up = R[:, 2]
        tilt_axis = np.cross(up, [0.0, 0.0, 1.0])  # rotation that brings the torso upright
        w = self.data.cvel[self._root][:3]
        w_h = w - np.dot(w, [0, 0, 1.0]) * np.array([0, 0, 1.0])
        com_h = max(float(self.data.subtree_com[self._root][2]), 0.1)
        k = self.assist_stiffness * self.mass * 9.81 * 0.3
        torque = k * tilt_axis - 0.1 * k * w_h
        self.data.xfrc_applied[self._root, 3:] = torque
        self._assist.append(float(np.linalg.norm(torque) / (self.mass * 9.81 * com_h)))

    def _root_pose(self) -> np.ndarray:
        return np.concatenate([self.data.xpos[self._root], self.data.xquat[self._root]]).copy()

    def _measure(self, applied: AppliedCommand) -> None:
        root = self._root_pose()
        yaw0 = float(yaw_of(self._prev_root[3:]))
        yaw1 = float(yaw_of(root[3:]))
        d = root[:2] - self._prev_root[:2]
        c, s = np.cos(yaw0), np.sin(yaw0)
        dyaw = (yaw1 - yaw0 + np.pi) % (2 * np.pi) - np.pi
        self._velocity = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], dyaw]) / DT
        self._prev_root = root
        self._window.append(self._velocity)
        p = applied.physical
        cmd_vel = np.array([p["walk.vx"], p["walk.vy"], p["walk.yaw_rate"]])
        cmd_head = np.array([p["head.yaw"], p["head.pitch"]])
        if np.max(np.abs(cmd_vel - self._last_cmd_vel)) > 1e-3:
            self._cmd_since = self.t
        if np.max(np.abs(cmd_head - self._last_cmd_head)) > 1e-3:
            self._head_since = self.t
        self._last_cmd_vel, self._last_cmd_head = cmd_vel, cmd_head
        walking = applied.frame.mode == "walk" and self.controller.mode == "walk" and self.controller.behavior is None
        if walking and self.t - self._cmd_since >= SETTLE_VELOCITY and len(self._window) == self._window.maxlen:
            self._vel_err.append(np.mean(self._window, axis=0) - cmd_vel)
        if self.controller.behavior is None and self.t - self._head_since >= SETTLE_HEAD:
            yaw, pitch = self.controller.head_angles(self.data)
            self._head_err.append(np.array([yaw, pitch]) - cmd_head)
        if applied.safety.deadman:
            self._deadman_steps += 1
        if self._fall_time is None and self.controller.fallen(self.data):
            self._fall_time = self.t

    # ------------------------------------------------------------------ the person
    def set_human(self, pose: np.ndarray | None) -> None:
        if pose is not None:
            pose = np.asarray(pose, dtype=np.float64)
            if pose.shape != (7,):
                raise ValidationError("human_pose", f"array of shape {pose.shape}", "expected (7,) world head pose")
            if not np.isfinite(pose).all():
                pose = None  # a lost mocap frame: the person is untracked this step
        self._human_pose = pose
        self.human.set(self.data, pose)
        if pose is not None and self.scene_config.capture_volume.contains(pose[:2]):
            self._last_tracked = pose.copy()

    # ------------------------------------------------------------------ observing
    def observe(self) -> Observation:
        d = self.data
        ctrl = self.controller
        names = ctrl.joint_names
        qadr, vadr = self._joint_adr
        tracked = self._human_pose is not None and self.scene_config.capture_volume.contains(self._human_pose[:2])
        return Observation(
            t=self.t,
            root_pose=self._root_pose(),
            head_pose=np.concatenate([d.xpos[self._head], d.xquat[self._head]]).copy(),
            velocity=self._velocity.copy(),
            joint_names=tuple(names),
            joint_pos=d.qpos[qadr].copy(),
            joint_vel=d.qvel[vadr].copy(),
            human_pose=self._last_tracked.copy(),
            human_tracked=bool(tracked),
            mode=ctrl.mode,
            behavior=ctrl.behavior,
            fallen=self._fall_time is not None,
        )

    def metrics(self) -> EpisodeMetrics:
        def rms(errs: list[np.ndarray], i: int) -> float:
            return float(np.sqrt(np.mean([e[i] ** 2 for e in errs]))) if errs else float("nan")

        sim = self._steps * DT
        return EpisodeMetrics(
            duration=sim,
            steps=self._steps,
            vx_error=rms(self._vel_err, 0),
            vy_error=rms(self._vel_err, 1),
            yaw_rate_error=rms(self._vel_err, 2),
            head_yaw_error=rms(self._head_err, 0),
            head_pitch_error=rms(self._head_err, 1),
            fell=self._fall_time is not None,
            fall_time=self._fall_time,
            assist_mean=float(np.mean(self._assist)) if self._assist else 0.0,
            assist_peak=float(np.max(self._assist)) if self._assist else 0.0,
            realtime_factor=sim / self._wall if self._wall > 0 else float("nan"),
            clamped=self._clamped,
            deadman_steps=self._deadman_steps,
        )

    # ------------------------------------------------------------------ pictures
    def render(self, width: int = 640, height: int = 480, camera: str | None = "track") -> np.ndarray:
        if self._renderer is None or (self._renderer.width, self._renderer.height) != (width, height):
            if self._renderer is not None:
                self._renderer.close()
            self._renderer = mujoco.Renderer(self.model, height, width)
        self._renderer.update_scene(self.data, camera=camera if camera is not None else -1)
        return self._renderer.render().copy()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def center_pose(x: float = 0.0, y: float = 0.0, yaw: float = 0.0, z: float = 0.0) -> np.ndarray:
    """A world pose (7,) at (x, y, z) facing ``yaw``: handy for resets."""
    return np.concatenate([[x, y, z], quat_from_yaw(yaw)])


__all__ = ["InterfaceError", "MujocoEmbodiment", "center_pose"]
