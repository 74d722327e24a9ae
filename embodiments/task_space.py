"""Behaviors defined once, in task space: where the robot looks, where its hands go, how its trunk leans
and crouches, as functions of the behavior's phase. Each robot plays them through
:class:`embodiments.retarget.TaskRetargeter` (mink IK on its own joints), so a behavior written here plays on
every robot that can: one with a neck turns its head, one without turns its waist, one without hands plays
the gaze and the lean. Per-robot joint-space clips remain for the behaviors a robot needs its own way.

Frames: the robot-heading frame (x forward, y left, z up, rotating with the robot's heading). Angles in
rad (gaze yaw + left, gaze pitch + down), positions in m.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from embodiments.behavior_player import bump as _bump
from embodiments.behavior_player import wave as _sin


@dataclass(frozen=True)
class TaskFrame:
    """What a task-space behavior asks at one instant, as offsets from what the robot does anyway.

    Attributes:
        gaze: (yaw, pitch) turn of the look direction, rad, about the heading frame's z then y axes.
        hands: side (``left``/``right``) -> hand displacement from its rest position (m, heading frame).
        lean: extra trunk pitch, rad (+ forward), for robots that can lean.
        crouch: extra lowering of the body, m (+ down), for robots that can crouch.
    """

    gaze: tuple[float, float] = (0.0, 0.0)
    hands: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)
    lean: float = 0.0
    crouch: float = 0.0

    def scaled(self, w: float) -> TaskFrame:
        """The frame at blend weight ``w`` (0..1)."""
        return TaskFrame((w * self.gaze[0], w * self.gaze[1]),
                         {s: tuple(w * v for v in p) for s, p in self.hands.items()}, w * self.lean, w * self.crouch)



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
}
