"""The motion-controller protocol: what a robot's controller offers the generic MuJoCo adapter.

A controller turns physical commands (units of the robot's :class:`~embodiments.capabilities.Capabilities`)
into actuator controls. The adapter calls :meth:`MotionController.command` at 50 Hz and
:meth:`MotionController.update` every ``dt`` seconds of physics.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import mujoco
import numpy as np


class MotionController(Protocol):
    #: Seconds between two :meth:`update` calls (a multiple of the physics step).
    dt: float
    #: Actuated joints the observation reports, in order.
    joint_names: tuple[str, ...]

    def reset(self, data: mujoco.MjData, center: np.ndarray) -> None:
        """Put the robot standing at ground pose ``center`` = (x, y, yaw) and the controller in stand."""

    def command(self, mode: str, physical: Mapping[str, float]) -> None:
        """The latest command: interface mode and physical targets keyed by channel name."""

    def start_behavior(self, name: str) -> bool:
        """Start a clip; False when it cannot start now (another is playing)."""

    def update(self, data: mujoco.MjData) -> None:
        """Write ``data.ctrl`` for the next ``dt``."""

    @property
    def mode(self) -> str:
        """The mode the robot is in now (it may lag the command while it stops or starts walking)."""

    @property
    def behavior(self) -> str | None:
        """The clip playing, or None."""

    def head_angles(self, data: mujoco.MjData) -> tuple[float, float]:
        """Measured head (yaw, pitch) relative to the torso (rad; + left, + down)."""

    def fallen(self, data: mujoco.MjData) -> bool:
        """Whether the robot has fallen."""
