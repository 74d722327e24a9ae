"""Long-stand drift: do the feet stay where they are while the robot stands and moves its body?

A study robot stands for minutes between walks while the operator squats it (head.height), leans it
(torso.pitch, torso.roll), looks around and plays clips. Feet that creep a few mm/s add up to centimetres
and walk the support away from under a CoM plan that does not know. :func:`long_stand` drives a robot
through such a stand and measures how far each foot moved over the floor.

The schedule (seeded): head.height squats at 0.2 Hz over the whole range, torso pitch and roll leaning on
slower sines, the head sweeping, and every ``clip_every`` seconds one of the robot's stand-mode clips that
keep the feet planted (clips that step by design, :data:`STEPPING_CLIPS`, are left out).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from embodiments.mujoco_adapter import MujocoEmbodiment
from embodiments.task_space import TASK_CLIPS
from interface import NEUTRAL, CommandFrame, ValidationError, behavior, channel_index
from interface.timing import DT

#: Behaviors that step on purpose (their feet are meant to move): the task-space ones with a stepping pattern.
STEPPING_CLIPS = frozenset(n for n, clip in TASK_CLIPS.items() if clip(0.5).step is not None)


@dataclass(frozen=True)
class StandDrift:
    """What a long stand did to the feet.

    Attributes:
        seconds: simulated seconds of standing (ends early at a fall).
        fell: whether the robot fell.
        foot_drift_m: per foot (``robot.foot_bodies`` order), ground-plane distance between the foot's
            position at the start and at the end (m, world frame).
        max_foot_drift_m: the largest ground-plane distance any foot reached from its start (m).
        clips: the clips played, in order.
    """

    seconds: float
    fell: bool
    foot_drift_m: tuple[float, ...]
    max_foot_drift_m: float
    clips: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def stand_clips(robot: MujocoEmbodiment) -> tuple[str, ...]:
    """The robot's clips that may start in stand and keep the feet planted."""
    return tuple(b for b in robot.capabilities().behaviors
                 if "stand" in behavior(b).modes and b not in STEPPING_CLIPS)


def long_stand(robot: MujocoEmbodiment, seconds: float = 300.0, seed: int = 0, clip_every: float = 8.0,
               settle: float = 1.0) -> StandDrift:
    """Stand ``seconds`` with squats, leaning, head motion and clips (see the module docstring); the feet's
    start is taken after ``settle`` seconds of quiet standing."""
    if not np.isfinite(seconds) or seconds <= 0:
        raise ValidationError("seconds", seconds, "expected a positive duration")
    rng = np.random.default_rng(seed)
    robot.reset(seed)
    quiet = CommandFrame(0.0, NEUTRAL.copy(), "stand")
    for _ in range(int(round(settle / DT))):
        robot.apply(quiet)
        robot.step()
    start = robot.foot_positions()[:, :2].copy()
    farthest = np.zeros(len(start))
    clips = stand_clips(robot)
    played: list[str] = []
    i_height, i_pitch, i_roll = (channel_index(c) for c in ("head.height", "torso.pitch", "torso.roll"))
    i_hyaw, i_hpitch = channel_index("head.yaw"), channel_index("head.pitch")
    phase = rng.uniform(0, 2 * np.pi, 5)
    n = int(round(seconds / DT))
    next_clip = clip_every
    fell = False
    k = 0
    for k in range(n):
        t = k * DT
        axes = NEUTRAL.copy()
        axes[i_height] = np.sin(2 * np.pi * 0.2 * t + phase[0])
        axes[i_pitch] = np.sin(2 * np.pi * 0.05 * t + phase[1])
        axes[i_roll] = np.sin(2 * np.pi * 0.07 * t + phase[2])
        axes[i_hyaw] = np.sin(2 * np.pi * 0.11 * t + phase[3])
        axes[i_hpitch] = 0.5 * np.sin(2 * np.pi * 0.13 * t + phase[4])
        clip = None
        if clips and t >= next_clip:
            clip = str(rng.choice(clips))
            next_clip += clip_every
            played.append(clip)
        applied = robot.apply(CommandFrame(t, axes, "stand", clip))
        if applied.behavior_rejected:
            played.pop()
        obs = robot.step()
        feet = robot.foot_positions()[:, :2]
        farthest = np.maximum(farthest, np.hypot(*(feet - start).T))
        if obs.fallen:
            fell = True
            break
    drift = np.hypot(*(robot.foot_positions()[:, :2] - start).T)
    return StandDrift(seconds=(k + 1) * DT, fell=fell, foot_drift_m=tuple(float(d) for d in drift),
                      max_foot_drift_m=float(farthest.max()), clips=tuple(played))
