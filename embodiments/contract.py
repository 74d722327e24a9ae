"""The adapter contract: what every robot provides, written against the interface schema only.

A task (closed-loop evaluation, data collection, the check probe) drives any robot through this API:

    robot = embodiments.get("bdx")()
    obs = robot.reset(seed=0)
    applied = robot.apply(command)   # after clamping and the safety layer: what really goes to the robot
    obs = robot.step()               # 1/50 s of physics
    robot.set_human(pose)            # the person's head pose for the next step (world frame)
    metrics = robot.metrics()

Frames: poses are world-frame ``(x, y, z, qw, qx, qy, qz)``; measured velocities are in the robot-heading
frame (``vx`` forward, ``vy`` left, m/s; ``yaw_rate`` rad/s, counter-clockwise).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, ClassVar, Self

import numpy as np

from embodiments.capabilities import Capabilities
from interface import ClampReport, CommandFrame, SafetyStatus


class EmbodimentUnavailable(FileNotFoundError):
    """A robot that cannot be built on this machine because files it needs are not here (a plug-in's
    assets, an optional controller's weights). Its message says what is missing and where to get it; the
    CLI skips such a robot under ``--embodiment all`` and the contract suite skips it with that reason."""


@dataclass(frozen=True, eq=False)
class Observation:
    """The robot and the human after a control step.

    Attributes:
        t: seconds since reset.
        root_pose: world root pose (7,).
        head_pose: world head pose (7,).
        velocity: measured (vx, vy, yaw_rate) of the root in its heading frame, averaged over the last
            control step (m/s, m/s, rad/s).
        joint_names: actuated joint names; joint_pos (rad), joint_vel (rad/s) in that order.
        human_pose: world head pose of the person (7,); the last tracked pose when not tracked.
        human_tracked: False while the person is outside the capture volume.
        mode: mode the controller is in; behavior: clip playing, or None.
        fallen: the robot has fallen (see the embodiment's fall rule).
    """

    t: float
    root_pose: np.ndarray
    head_pose: np.ndarray
    velocity: np.ndarray
    joint_names: tuple[str, ...]
    joint_pos: np.ndarray
    joint_vel: np.ndarray
    human_pose: np.ndarray
    human_tracked: bool
    mode: str
    behavior: str | None
    fallen: bool


@dataclass(frozen=True)
class AppliedCommand:
    """What :meth:`Embodiment.apply` did with a command.

    Attributes:
        frame: the command that went to the motion controller (clamped, through the safety layer).
        clamp: values the clamp moved.
        safety: the safety layer's status this tick.
        physical: physical targets by channel name (units of the robot's capabilities).
        ignored_channels: channels sent away from neutral that this robot does not support.
        behavior_started: behavior clip started by this command, if any.
        behavior_rejected: behavior this robot could not start now, and why (e.g. a clip is playing).
    """

    frame: CommandFrame
    clamp: ClampReport
    safety: SafetyStatus
    physical: Mapping[str, float]
    ignored_channels: tuple[str, ...] = ()
    behavior_started: str | None = None
    behavior_rejected: tuple[str, str] | None = None


@dataclass(frozen=True)
class EpisodeMetrics:
    """Per-episode measurements (since the last reset).

    Velocity errors compare the commanded physical velocity with the measured one averaged over a sliding
    1 s window, on walk-mode frames at least 1 s after the last command change; head errors compare
    commanded and measured head angles relative to the torso (rad). Assist is the external stabilizing
    wrench on the root as a fraction of body weight (0 when assist is off).
    """

    duration: float
    steps: int
    vx_error: float
    vy_error: float
    yaw_rate_error: float
    head_yaw_error: float
    head_pitch_error: float
    fell: bool
    fall_time: float | None
    assist_mean: float
    assist_peak: float
    realtime_factor: float
    clamped: int
    deadman_steps: int
    extra: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {k: (dict(v) if isinstance(v, Mapping) else v) for k, v in self.__dict__.items()}


class Embodiment(ABC):
    """One robot behind the operator interface. Subclasses register under :attr:`name`."""

    #: Registry name.
    name: ClassVar[str]

    @abstractmethod
    def capabilities(self) -> Capabilities:
        """What each channel drives on this robot and which behaviors it plays."""

    @abstractmethod
    def reset(self, seed: int = 0, root_pose: np.ndarray | None = None,
              human_pose: np.ndarray | None = None) -> Observation:
        """Start an episode: robot standing at ``root_pose`` (default origin facing +x), deterministic in
        ``seed``."""

    @abstractmethod
    def apply(self, command: CommandFrame | Mapping[str, Any] | np.ndarray | None) -> AppliedCommand:
        """Hand the robot a new command (a frame, a ``{channel: value}`` mapping or a 10-vector in walk
        mode), or None when none arrived this tick. Values out of range are clamped and reported; NaN,
        unknown names and behaviors this robot does not play are refused with a clear error."""

    @abstractmethod
    def step(self) -> Observation:
        """Advance one control period (1/50 s) of physics."""

    @abstractmethod
    def observe(self) -> Observation:
        """The current observation, without stepping."""

    @abstractmethod
    def set_human(self, pose: np.ndarray | None) -> None:
        """The person's world head pose for the coming steps; None removes them from the scene."""

    @abstractmethod
    def metrics(self) -> EpisodeMetrics:
        """Measurements of the episode so far."""

    @property
    def body_weight(self) -> float:
        """The robot's weight, N (default: the nominal mass of its capabilities times 9.81)."""
        return float(self.capabilities().mass) * 9.81

    def push(self, force: np.ndarray, seconds: float) -> float:
        """An external push: constant ``force`` (N, world frame) on the root body at its centre of mass for
        ``seconds`` of physics from the next :meth:`step` on; returns how long it really lasts, s. Robots
        that cannot be pushed raise NotImplementedError (the check's push probe then says so)."""
        raise NotImplementedError(f"{self.name} cannot be pushed")

    def render(self, width: int = 640, height: int = 480, camera: str | None = None) -> np.ndarray:
        """An RGB image (H, W, 3) of the scene; robots without rendering raise NotImplementedError."""
        raise NotImplementedError(f"{self.name} does not render")

    def close(self) -> None:  # noqa: B027 - optional hook: a robot without resources to free keeps the no-op
        """Free renderers and other resources."""

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
