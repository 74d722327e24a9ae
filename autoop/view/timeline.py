"""One episode or rollout as the frames a timeline viewer shows: what :mod:`autoop.view.rrd` logs.

Frames and units (those of :mod:`interface.poses`): poses are ``(x, y, z, qw, qx, qy, qz)`` in the world
frame (z up, metres, quaternions w-x-y-z), the human pose the head (hat), the robot pose the root. Frame
``k`` is at ``t[k]`` seconds from the first frame, on the 50 Hz control grid.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from interface import BEHAVIOR_NAMES, MODES, NUM_CHANNELS, POSE_DIM
from interface.timing import DT

if TYPE_CHECKING:
    from autoop.data.episode import Episode
    from autoop.eval.rollout import Rollout


@dataclass(frozen=True, eq=False)
class Timeline:
    """T frames of one session, ready to log.

    Attributes:
        name: the recording's name in the viewer ("episode 3 of sim_data", "scripted on bdx, episode 0, seed 0").
        t: ``(T,)`` float64 seconds from the first frame (frame k at k / 50 s).
        human_pose: ``(T, 7)`` world head pose (on untracked frames the last tracked one).
        robot_pose: ``(T, 7)`` world root pose.
        tracked: ``(T,)`` bool, whether the person was inside the capture volume (seen by the operator/policy).
        axes: ``(T, 10)`` the commands' channels, normalized units (``interface.CHANNEL_NAMES`` order).
        mode: ``(T,)`` int mode codes (index into ``interface.MODES``).
        behaviors: ``(frame, behavior name)`` of each behavior event, in frame order.
        fall_time: seconds from the first frame when the robot fell (a rollout stops there), else None.
        info: JSON-ready details shown with the recording (mood, embodiment, operator, policy, seed...).
    """

    name: str
    t: np.ndarray
    human_pose: np.ndarray
    robot_pose: np.ndarray
    tracked: np.ndarray
    axes: np.ndarray
    mode: np.ndarray
    behaviors: tuple[tuple[int, str], ...] = ()
    fall_time: float | None = None
    info: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        n = len(self.t)
        shapes = {"human_pose": (n, POSE_DIM), "robot_pose": (n, POSE_DIM), "tracked": (n,),
                  "axes": (n, NUM_CHANNELS), "mode": (n,)}
        for name, shape in shapes.items():
            got = np.shape(getattr(self, name))
            if got != shape:
                raise ValueError(f"Timeline.{name}: expected shape {shape}, got {got}")
        if n < 1:
            raise ValueError("Timeline: needs at least one frame")
        for k, b in self.behaviors:
            if not 0 <= k < n or b not in BEHAVIOR_NAMES[1:]:
                raise ValueError(f"Timeline.behaviors: ({k}, {b!r}) is not a behavior on one of the {n} frames")

    def __len__(self) -> int:
        return len(self.t)

    @property
    def modes(self) -> list[str]:
        """The mode name of each frame."""
        return [MODES[int(m)] for m in self.mode]


def from_episode(episode: Episode, name: str, info: Mapping[str, Any] | None = None) -> Timeline:
    """A recorded :class:`~autoop.data.episode.Episode` (its capture times start the timeline at 0)."""
    c = episode.commands
    events = tuple((int(k), BEHAVIOR_NAMES[int(c.behavior[k])]) for k in np.flatnonzero(c.behavior > 0))
    details = {**episode.meta.to_dict(), "capture_start_s": float(c.t[0]), "frames": len(episode),
               **dict(info or {})}
    return Timeline(name=name, t=np.asarray(c.t - c.t[0], dtype=np.float64),
                    human_pose=np.asarray(episode.human_pose, dtype=np.float64),
                    robot_pose=np.asarray(episode.robot_pose, dtype=np.float64),
                    tracked=np.asarray(episode.human_tracked, dtype=bool),
                    axes=np.asarray(c.axes, dtype=np.float64), mode=np.asarray(c.mode, dtype=np.int64),
                    behaviors=events, info=details)


def from_rollout(rollout: Rollout, name: str, info: Mapping[str, Any] | None = None) -> Timeline:
    """A closed-loop :class:`~autoop.eval.rollout.Rollout`: frame k is control tick k (the poses before its
    command, the command sent at it); its behavior events are at their ticks."""
    n = len(rollout.axes)
    events = tuple((round(t / DT), b) for t, b in rollout.behaviors)
    details = {"mood": rollout.mood, "policy": rollout.policy, "seed": rollout.seed, "frames": n,
               "fell": rollout.fell, "fall_time_s": rollout.fall_time, **dict(info or {})}
    return Timeline(name=name, t=np.arange(n) * DT, human_pose=np.asarray(rollout.human_poses, dtype=np.float64),
                    robot_pose=np.asarray(rollout.robot_poses, dtype=np.float64),
                    tracked=np.asarray(rollout.tracked, dtype=bool), axes=np.asarray(rollout.axes, dtype=np.float64),
                    mode=np.array([MODES.index(m) for m in rollout.modes], dtype=np.int64),
                    behaviors=events, fall_time=rollout.fall_time, info=details)
