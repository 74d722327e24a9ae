"""The person in a teleoperation session: simulated, replayed from a recording, or driven live.

Every source gives the person's HEAD pose in the **world frame** ``(x, y, z, qw, qx, qy, qz)`` (metres),
one per 50 Hz tick: :meth:`PersonSource.reset` the first, :meth:`PersonSource.step` each next one given the
robot's world root pose. ``known`` is False on a tick where the source has no pose of the person (a
replay's untracked frames, or past its end): the session then counts them as untracked, as mocap would.
"""

from __future__ import annotations

import math
from typing import Protocol

import numpy as np

from autoop.data.episode import Episode
from autoop.hri.human import Habits, Participant, SimulatedHuman, head_quat
from autoop.teleop.devices import InputDevice
from embodiments.scene import CaptureVolume
from interface import quat_from_yaw, yaw_of


class PersonSource(Protocol):
    """Where the person's head pose comes from (see the module docstring)."""

    known: bool

    def reset(self) -> np.ndarray:
        """The first head pose (7,), world frame."""
        ...

    def step(self, dt: float, robot_pose: np.ndarray) -> np.ndarray:
        """The head pose (7,) ``dt`` seconds later, given the robot's world root pose (7,)."""
        ...


class SimulatedPerson:
    """The simulated participant of :mod:`autoop.hri.human` (seeded: one seed, one person and trajectory)."""

    known = True

    def __init__(self, participant: Participant, volume: CaptureVolume, seed: int,
                 habits: Habits | None = None) -> None:
        self.participant = participant
        self._human = SimulatedHuman(participant, volume, np.random.default_rng(seed), habits or Habits())

    def reset(self) -> np.ndarray:
        return self._human.reset()

    def step(self, dt: float, robot_pose: np.ndarray) -> np.ndarray:
        return self._human.step(dt, robot_pose)


class ReplayedPerson:
    """The head poses of a recorded episode, frame by frame (the robot does not change them). Past the
    recording's end the last pose is held and ``known`` is False."""

    def __init__(self, episode: Episode) -> None:
        self.episode = episode
        self._k = 0
        self.known = True

    @property
    def start_robot_pose(self) -> np.ndarray:
        """Where the recording's robot started: a session places its robot there (on the ground)."""
        p = np.asarray(self.episode.robot_pose[0], dtype=np.float64)
        return np.concatenate([[p[0], p[1], 0.0], quat_from_yaw(float(yaw_of(p[3:])))])

    def _at(self, k: int) -> np.ndarray:
        n = len(self.episode)
        self.known = k < n and bool(self.episode.human_tracked[k])
        return np.asarray(self.episode.human_pose[min(k, n - 1)], dtype=np.float64)

    def reset(self) -> np.ndarray:
        self._k = 0
        return self._at(0)

    def step(self, dt: float, robot_pose: np.ndarray) -> np.ndarray:
        self._k += max(1, round(dt * self.episode.fps))
        return self._at(self._k)


class DrivenPerson:
    """A person steered live by a second input device: left stick walks (y forward, x to the person's right,
    up to ``speed`` m/s, in the person's heading frame), right stick x turns (right = clockwise, up to
    ``turn_rate`` rad/s). The head is at ``height`` m looking slightly down; the person stays inside the
    capture volume."""

    known = True

    def __init__(self, device: InputDevice, volume: CaptureVolume, start: tuple[float, float, float] = (2.0, 0.0, math.pi),
                 speed: float = 1.2, turn_rate: float = 1.5, height: float = 1.7) -> None:
        self.device = device
        self.volume = volume
        self.start = start
        self.speed, self.turn_rate, self.height = speed, turn_rate, height
        self._t = 0.0

    def _pose(self) -> np.ndarray:
        return np.array([self._x, self._y, self.height, *head_quat(self._yaw, 0.06)])

    def reset(self) -> np.ndarray:
        self._x, self._y, self._yaw = self.start
        self._t = 0.0
        return self._pose()

    def step(self, dt: float, robot_pose: np.ndarray) -> np.ndarray:
        self._t += dt
        s = self.device.poll(self._t)
        fwd, right = s.axis("left_stick_y") * self.speed, s.axis("left_stick_x") * self.speed
        c, si = math.cos(self._yaw), math.sin(self._yaw)
        cx, cy = self.volume.center
        hx, hy = 0.5 * self.volume.size[0], 0.5 * self.volume.size[1]
        self._x = min(max(self._x + dt * (c * fwd + si * right), cx - hx), cx + hx)
        self._y = min(max(self._y + dt * (si * fwd - c * right), cy - hy), cy + hy)
        self._yaw = (self._yaw - dt * s.axis("right_stick_x") * self.turn_rate + math.pi) % (2 * math.pi) - math.pi
        return self._pose()
