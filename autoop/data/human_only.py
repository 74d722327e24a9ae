"""Human-only episodes: a person's motion from elsewhere (a lab's mocap, no operator), for evaluation.

``autoop data import FILE.csv DS --human-only`` reads only the time, the person's head pose and the
tracked flag (:mod:`autoop.data.csv_log`). The episode still has every column of the dataset format, so
they hold what evaluation needs and nothing invented that could pass for an operator:

* the robot pose column holds the robot's **start pose** (:func:`robot_start_pose`) on every frame:
  evaluation (:func:`autoop.eval.rollout.start_pose`) reads the first frame's x, y and yaw;
* the commands are neutral channels (:data:`interface.NEUTRAL`), mode ``stand`` and no behavior;
* ``meta.extra["human_only"]`` is True, and ``meta.extra["start_pose"]`` records the rule's choice.

Training and calibration leave such episodes out (:func:`is_human_only`): there is no operator to imitate.

The start-pose rule (world frame, metres, radians): take the person's first tracked frame, their head
position ``p`` (x, y) and heading ``h`` (the yaw of the head quaternion). The robot stands
:data:`START_DISTANCE_M` from ``p`` along the first of the directions ``h`` (in front of the person),
``h + pi/2`` (their left), ``h - pi/2`` (their right), ``h + pi`` (behind them) whose point lies inside the
simulated capture volume (:data:`CAPTURE_CENTER_M`, :data:`CAPTURE_SIZE_M`); if none does, in front. It
faces the person (yaw = direction + pi), on the ground (z = 0).

The person in simulation is visual only (a kinematic mocap body without collisions): a replayed person who
walks where the robot is walks through it. Evaluation reports the closest approach (``closest_m``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from interface import quat_from_yaw, yaw_of

if TYPE_CHECKING:
    from autoop.data.episode import EpisodeMeta
    from autoop.data.store import Dataset

#: Distance (m) of the robot's start from the person: the default mood's preferred distance, the comfortable
#: distance the scripted operator keeps (``autoop.hri.operator.POLICIES["default"].distance``; restated so
#: that the data package does not import the simulation, and tested to agree).
START_DISTANCE_M: float = 1.2
#: The simulated capture volume (``embodiments.scene.CaptureVolume()``): centre (x, y) and size (m), world frame.
CAPTURE_CENTER_M: tuple[float, float] = (0.0, 0.0)
CAPTURE_SIZE_M: tuple[float, float] = (6.0, 6.0)
#: The rule's directions, in order of preference, as offsets (rad) from the person's heading.
SIDES: tuple[tuple[str, float], ...] = (("front", 0.0), ("left", math.pi / 2), ("right", -math.pi / 2),
                                        ("behind", math.pi))


@dataclass(frozen=True)
class StartPose:
    """Where the robot starts a replayed human-only track.

    Attributes:
        pose: ``(7,)`` world root pose (x, y, z = 0, qw, qx, qy, qz), facing the person.
        side: which side of the person: ``front``, ``left``, ``right`` or ``behind`` (:data:`SIDES`).
        frame: the frame of the person's first tracked pose the rule used.
        distance_m: the distance to the person's head in the ground plane (m).
    """

    pose: np.ndarray
    side: str
    frame: int
    distance_m: float

    def to_dict(self) -> dict[str, object]:
        """JSON-ready, for ``meta.extra["start_pose"]``."""
        return {"rule": "first tracked frame, facing the person, front/left/right/behind inside the capture volume",
                "side": self.side, "frame": self.frame, "distance_m": self.distance_m,
                "x": float(self.pose[0]), "y": float(self.pose[1]), "yaw": float(yaw_of(self.pose[3:]))}


def _inside(xy: np.ndarray, center: tuple[float, float], size: tuple[float, float]) -> bool:
    return bool(np.all(np.abs(xy - np.asarray(center)) <= 0.5 * np.asarray(size)))


def robot_start_pose(human_pose: np.ndarray, tracked: np.ndarray, distance: float = START_DISTANCE_M,
                     center: tuple[float, float] = CAPTURE_CENTER_M,
                     size: tuple[float, float] = CAPTURE_SIZE_M) -> StartPose:
    """The robot's start pose for a human-only track (the rule in the module docstring).

    Args:
        human_pose: ``(T, 7)`` world head poses (metres, unit quaternions w-x-y-z).
        tracked: ``(T,)`` bool; the first True frame is used (frame 0 if none is).
        distance: metres from the person's head, in the ground plane.
        center, size: the capture volume the start point should lie in (m).
    """
    if not (math.isfinite(distance) and distance > 0):
        raise ValueError(f"distance: expected a finite number > 0 (m), got {distance!r}")
    frame = int(np.argmax(tracked)) if np.any(tracked) else 0
    head = np.asarray(human_pose[frame], dtype=np.float64)
    heading = float(yaw_of(head[3:]))
    chosen = SIDES[0]
    for side in SIDES:
        a = heading + side[1]
        if _inside(head[:2] + distance * np.array([math.cos(a), math.sin(a)]), center, size):
            chosen = side
            break
    a = heading + chosen[1]
    xy = head[:2] + distance * np.array([math.cos(a), math.sin(a)])
    yaw = math.atan2(math.sin(a + math.pi), math.cos(a + math.pi))
    pose = np.concatenate([xy, [0.0], quat_from_yaw(yaw)])
    return StartPose(pose, chosen[0], frame, float(distance))


def is_human_only(meta: EpisodeMeta) -> bool:
    """Whether an episode is a human-only track (imported with ``--human-only``): no operator commands."""
    return bool(meta.extra.get("human_only", False))


def human_only_episodes(dataset: Dataset) -> list[int]:
    """Indices of the usable (not quarantined) human-only episodes of ``dataset``, ascending."""
    return [i for i in dataset.usable if is_human_only(dataset.episodes[i].meta)]
