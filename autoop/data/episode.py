"""One recorded session of an operator driving a robot with a person around it, on the 50 Hz grid.

Frames: poses are in the **world frame** (z up, metres, quaternions w-x-y-z, see :mod:`interface.poses`).
The human pose is the head (hat) pose, the robot pose the root pose. Frame ``k`` is at
``capture_time[0] + k / fps`` seconds on the session clock.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from interface import MOODS, POSE_DIM, SCHEMA_VERSION, CommandBatch, ValidationError, check_poses
from interface.errors import UnknownNameError
from interface.poses import POSE_FIELDS, canonical_quat
from interface.timing import CONTROL_HZ

#: Tolerance (s) on the spacing of the frame grid.
GRID_TOL: float = 1e-6
#: Largest plausible |x|, |y| or |z| (m) of a recorded pose, world frame: a capture volume and the studio
#: around it span tens of metres; a value beyond it is a unit or mocap error (1e30 from a bad cell made a
#: normalization std of 1e28, issue 21), refused before anything is written.
POSITION_LIMIT_M: float = 50.0
#: The values of ``meta.extra["split"]``: an episode without one counts as train.
SPLITS: tuple[str, ...] = ("train", "test")
#: A float32 quaternion whose norm is this close to 1 is unit already (float32 rounding of a unit one).
_F32_UNIT_TOL: float = 4 * float(np.finfo(np.float32).eps)


@dataclass(frozen=True)
class EpisodeMeta:
    """Who and what an episode is.

    Attributes:
        mood: the mood the operator was asked to express (one of ``interface.MOODS``).
        embodiment: robot the session was recorded on (an embodiment name, or a free label for real logs).
        operator: operator id.
        participant: id of the person interacting with the robot.
        source: where it came from (``"csv:<file name>"``, ``"sim"``...).
        schema_version: operator-interface schema version of the commands.
        seed: random seed of a simulated episode, else None.
        extra: JSON-serializable free-form details.
    """

    mood: str
    embodiment: str = "unknown"
    operator: str = "unknown"
    participant: str = "unknown"
    source: str = "unknown"
    schema_version: int = SCHEMA_VERSION
    seed: int | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.mood not in MOODS:
            raise UnknownNameError("mood", self.mood, MOODS, "episode metadata")
        if self.schema_version != SCHEMA_VERSION:
            raise ValidationError(
                "schema_version", self.schema_version, f"this AutoOp reads schema version {SCHEMA_VERSION}"
            )
        try:
            json.dumps(dict(self.extra))
        except (TypeError, ValueError) as e:
            raise ValidationError("extra", self.extra, f"must be JSON-serializable ({e})") from None

    def to_dict(self) -> dict[str, Any]:
        return {
            "mood": self.mood,
            "embodiment": self.embodiment,
            "operator": self.operator,
            "participant": self.participant,
            "source": self.source,
            "schema_version": self.schema_version,
            "seed": self.seed,
            "extra": dict(self.extra),
        }


@dataclass(frozen=True, eq=False)
class Episode:
    """A session on the 50 Hz grid.

    Attributes:
        meta: :class:`EpisodeMeta`.
        human_pose: ``(T, 7)`` float32 world head pose; on untracked frames it holds the last tracked
            pose (never NaN), and ``human_tracked`` is False.
        robot_pose: ``(T, 7)`` float32 world root pose.
        human_tracked: ``(T,)`` bool, False where the human was outside the tracked volume.
        commands: :class:`interface.CommandBatch` of T frames; its ``t`` is the capture time (s).
        fps: frame rate, 50.
    """

    meta: EpisodeMeta
    human_pose: np.ndarray
    robot_pose: np.ndarray
    human_tracked: np.ndarray
    commands: CommandBatch
    fps: int = CONTROL_HZ

    def __post_init__(self) -> None:
        n = len(self.commands)
        if n < 1:
            raise ValidationError("commands", n, "an episode needs at least one frame")
        for name in ("human_pose", "robot_pose"):
            arr = np.asarray(getattr(self, name))
            if arr.shape != (n, POSE_DIM):
                raise ValidationError(name, f"array of shape {arr.shape}", f"expected ({n}, {POSE_DIM})")
            checked = check_poses(arr, name)
            far = np.abs(checked[:, :3]) > POSITION_LIMIT_M
            if far.any():
                i, k = (int(v) for v in np.argwhere(far)[0])
                raise ValidationError(f"{name}.{POSE_FIELDS[k]}", float(checked[i, k]),
                                      f"outside the plausible range [-{POSITION_LIMIT_M:g}, {POSITION_LIMIT_M:g}] m "
                                      "of a position in the capture volume", f"frame {i}")
            checked = checked.astype(np.float32)
            # Keep float32 poses that are unit and canonical already (e.g. read back from a dataset) bit for
            # bit: normalizing them again in float64 would move some components by one ulp.
            raw = np.asarray(arr, dtype=np.float64).astype(np.float32)
            q = raw[:, 3:].astype(np.float64)
            keep = (np.abs(np.linalg.norm(q, axis=1) - 1.0) <= _F32_UNIT_TOL) & (canonical_quat(q) == q).all(axis=1)
            checked = np.where(keep[:, None], raw, checked)
            checked.setflags(write=False)
            object.__setattr__(self, name, checked)
        tracked = np.asarray(self.human_tracked)
        if tracked.shape != (n,) or tracked.dtype != np.bool_:
            raise ValidationError("human_tracked", f"{tracked.dtype} array of shape {tracked.shape}",
                                  f"expected bool ({n},)")
        tracked = tracked.copy()
        tracked.setflags(write=False)
        object.__setattr__(self, "human_tracked", tracked)
        if self.fps != CONTROL_HZ:
            raise ValidationError("fps", self.fps, f"recordings are on the {CONTROL_HZ} Hz grid")
        if n > 1:
            step = np.diff(self.commands.t)
            bad = np.abs(step - 1.0 / self.fps) > GRID_TOL
            if bad.any():
                i = int(np.argmax(bad)) + 1
                raise ValidationError("commands.t", float(self.commands.t[i]),
                                      f"frames must be 1/{self.fps} s apart (got {step[i - 1]:.6f} s)", f"frame {i}")

    def __len__(self) -> int:
        return len(self.commands)

    @property
    def capture_time(self) -> np.ndarray:
        """``(T,)`` float64 capture times in seconds."""
        return self.commands.t

    @property
    def duration(self) -> float:
        """Seconds covered by the frames (T / fps)."""
        return len(self) / self.fps

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Episode):
            return NotImplemented
        return (
            self.meta == other.meta
            and self.fps == other.fps
            and np.array_equal(self.human_pose, other.human_pose)
            and np.array_equal(self.robot_pose, other.robot_pose)
            and np.array_equal(self.human_tracked, other.human_tracked)
            and self.commands == other.commands
        )

    __hash__ = None  # type: ignore[assignment]  # compared by its arrays: not hashable

    def __repr__(self) -> str:
        return (f"Episode(mood={self.meta.mood!r}, frames={len(self)}, seconds={self.duration:.2f}, "
                f"embodiment={self.meta.embodiment!r}, source={self.meta.source!r})")


def grid_times(start: float, n: int, fps: int = CONTROL_HZ) -> np.ndarray:
    """``n`` frame times from ``start`` on the ``fps`` grid (float64 seconds)."""
    return start + np.arange(n, dtype=np.float64) / fps


def frames_in(duration: float, fps: int = CONTROL_HZ) -> int:
    """Number of grid frames in ``[0, duration]`` (inclusive of both ends when they fall on the grid)."""
    return int(math.floor(duration * fps + 1e-9)) + 1
