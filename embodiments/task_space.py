"""Behaviors defined once, in task space: where the robot looks, where its hands go, how its trunk leans
and crouches, and how it steps, as functions of the behavior's phase. Each robot plays them through
:class:`embodiments.retarget.TaskRetargeter` (mink IK on its own joints), so a behavior written here plays on
every robot that can: one with a neck turns its head, one without turns its waist, one without hands plays
the gaze and the lean. A stepping pattern (:class:`Stepping`) is handed to the robot's own footstep
planner, which turns in place or marks time with it for as long as the behavior plays. Per-robot
joint-space clips remain for the behaviors a robot needs its own way.

Frames: the robot-heading frame (x forward, y left, z up, rotating with the robot's heading). Angles in
rad (gaze yaw + left, gaze pitch + down), positions in m.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from embodiments.behavior_player import bump as _bump
from embodiments.behavior_player import wave as _sin
from embodiments.locomotion.gait import GaitConfig, swing_height


@dataclass(frozen=True)
class Stepping:
    """Stepping in place while a behavior plays, heading frame: the robot's footstep planner walks with
    this command from the behavior's first frame to its last, then comes to a stand.

    Attributes:
        vx, vy: stepping velocity, m/s (x forward, y left).
        yaw_rate: turning rate, rad/s (+ left). A robot delivers what its walking ranges allow: the generic
            walker clamps the command to the ranges its robot declares.
        energy: gait.energy of the steps, 0..1 (step period and swing height).
        lift: peak foot lift as a multiple of the robot's own swing height at that energy (1: its normal
            steps; more: higher, stamping steps), so one number fits a 0.6 m biped and a 1.7 m humanoid.
    """

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    energy: float = 0.5
    lift: float = 1.0

    def swing_height(self, gait: GaitConfig) -> float:
        """Peak foot lift (m) of these steps on a robot with footstep settings ``gait``."""
        return self.lift * swing_height(gait, self.energy)


@dataclass(frozen=True)
class TaskFrame:
    """What a task-space behavior asks at one instant, as offsets from what the robot does anyway.

    Attributes:
        gaze: (yaw, pitch) turn of the look direction, rad, about the heading frame's z then y axes.
        hands: side (``left``/``right``) -> hand displacement from its rest position (m, heading frame).
        lean: extra trunk pitch, rad (+ forward), for robots that can lean.
        crouch: extra lowering of the body, m (+ down), for robots that can crouch.
        step: a stepping pattern to walk with while the behavior plays, or None (stand on both feet). It is
            a command, not an offset, so it does not scale with the blend weight.
    """

    gaze: tuple[float, float] = (0.0, 0.0)
    hands: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    lean: float = 0.0
    crouch: float = 0.0
    step: Stepping | None = None

    def scaled(self, w: float) -> TaskFrame:
        """The frame at blend weight ``w`` (0..1)."""
        return TaskFrame((w * self.gaze[0], w * self.gaze[1]),
                         {s: tuple(w * v for v in p) for s, p in self.hands.items()}, w * self.lean, w * self.crouch,
                         self.step)

_SPIN = Stepping(yaw_rate=1.1, energy=0.5)
_STOMP = Stepping(energy=1.0, lift=1.27)

#: The task-space behaviors, by catalog name: phase (0..1) -> TaskFrame.
TASK_CLIPS: dict[str, Callable[[float], TaskFrame]] = {
    # two dips of the gaze
    "nod": lambda p: TaskFrame(gaze=(0.0, 0.25 * max(0.0, _sin(p, 2)))),
    # two and a half shakes of the gaze, left and right
    "head_shake": lambda p: TaskFrame(gaze=(0.3 * _sin(p, 2.5), 0.0)),
    # a glance up, then a look to the side
    "peek": lambda p: TaskFrame(gaze=(0.5 * _bump((p - 0.4) / 0.6), -0.25 * _bump(p / 0.5))),
    # the trunk forward and the gaze down with it
    "bow": lambda p: TaskFrame(gaze=(0.0, 0.2 * _bump(p)), lean=0.25 * _bump(p)),
    # sinking a little, trunk and gaze dropping
    "sigh": lambda p: TaskFrame(gaze=(0.0, 0.3 * _bump(p)), lean=0.1 * _bump(p), crouch=0.03 * _bump(p)),
    # a slow look to the left and the right and back, eyes a little up
    "look_around": lambda p: TaskFrame(gaze=(0.7 * float(np.sin(2 * np.pi * p)) * _bump(p), -0.1 * _bump(p))),
    # head turned well away and down, as if ignoring someone
    "look_away": lambda p: TaskFrame(gaze=(0.8 * _bump(p), 0.2 * _bump(p))),
    # hands up in front of the face, head down, trunk forward and low
    "cower": lambda p: TaskFrame(gaze=(0.0, 0.35 * _bump(p)), lean=0.15 * _bump(p), crouch=0.05 * _bump(p),
                                 hands={"left": (0.12 * _bump(p), 0.0, 0.22 * _bump(p)),
                                        "right": (0.12 * _bump(p), 0.0, 0.22 * _bump(p))}),
    # turning in place, 1.1 rad/s asked for 6 s (bdx turns 3.4 rad, G1 at its 0.8 rad/s 4.0, TALOS at 0.4 2.2:
    # their planners turn on the leading foot's steps), the gaze leading a little
    "spin": lambda p: TaskFrame(gaze=(0.3 * _bump(p), 0.0), step=_SPIN),
    # marking time with high, energetic steps, trunk forward and the gaze down at the feet
    "stomp": lambda p: TaskFrame(gaze=(0.0, 0.25 * _bump(p)), lean=0.08 * _bump(p), step=_STOMP),
}
