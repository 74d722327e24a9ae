"""Motion features a person watching the robot can see, from a recorded episode or a simulated rollout.

A :class:`Motion` is the common view of both: world root poses of robot and human, the commands sent
(head pitch/yaw/roll, torso, gait energy are what the robot's body shows), stand/walk, and the discrete
behaviors played; for a simulated rollout also the executed world head pose (the body that carries the
robot's head: bdx's head, g1's torso). :func:`features` summarises a window of it into
:data:`FEATURE_NAMES`, and with ``body=True`` also into :data:`BODY_FEATURE_NAMES`: the executed posture as
the robot's body shows it, in place of the commanded channels (docs/studies.md "What the observers see").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from interface import BEHAVIOR_NAMES, CHANNEL_NAMES, MODES, quat_conj, quat_mul, wrap_angle, yaw_of
from interface.timing import DT

#: Behaviors that can be seen (``none`` excluded), each a rate per minute feature.
VISIBLE_BEHAVIORS: tuple[str, ...] = tuple(b for b in BEHAVIOR_NAMES if b != "none")
_POSE_CHANNELS = ("head.pitch", "head.yaw", "head.roll", "head.height", "torso.pitch", "torso.roll", "gait.energy")
FEATURE_NAMES: tuple[str, ...] = (
    "speed_mean", "speed_std", "speed_p90", "turn_rate_mean", "distance_mean", "distance_std", "distance_min",
    "approach_rate", "facing_error_mean", "facing_fraction", "path_directness", "stand_fraction",
    "behaviors_per_min",
    *(f"{c}_mean" for c in _POSE_CHANNELS), *(f"{c}_std" for c in _POSE_CHANNELS),
    *(f"{b}_per_min" for b in VISIBLE_BEHAVIORS),
)


#: The executed posture of a simulated rollout (:func:`body_features`): the head body's yaw, pitch and
#: roll relative to the root (rad; ZYX angles of ``R_root^T R_head``), its height above the floor (m),
#: the root's pitch and roll (rad; how the trunk leans), means and SDs; and the SD of the root's height
#: (m; the bob of the gait).
_BODY_SIGNALS = ("head_rel_yaw", "head_rel_pitch", "head_rel_roll", "head_z", "root_pitch", "root_roll")
BODY_FEATURE_NAMES: tuple[str, ...] = (*(f"{c}_mean" for c in _BODY_SIGNALS), *(f"{c}_std" for c in _BODY_SIGNALS),
                                       "root_z_std")

_MOTION = tuple(n for n in FEATURE_NAMES if not n.startswith(tuple(f"{c}_" for c in _POSE_CHANNELS)))
#: Feature sets: ``all``; ``motion`` (root path, distance, facing, stand/walk and behaviors; without
#: the commanded head/torso/gait channels, whose small offsets a person may not perceive); ``body``
#: (``motion`` and the executed posture, :data:`BODY_FEATURE_NAMES`, in place of the commanded channels:
#: what a person watching the robot can see; needs motions with ``head`` poses).
FEATURE_SETS: dict[str, tuple[str, ...]] = {
    "all": FEATURE_NAMES,
    "motion": _MOTION,
    "body": (*_MOTION, *BODY_FEATURE_NAMES),
}


@dataclass(frozen=True, eq=False)
class Motion:
    """``robot``, ``human``: ``(T, 7)`` world poses; ``axes`` ``(T, 10)``; ``stand`` ``(T,)`` bool;
    ``events``: ``(frame, behavior name)`` pairs; ``head``: ``(T, 7)`` executed world pose of the robot's head
    body, or None (a recorded episode, a rollout cached before it was recorded)."""

    robot: np.ndarray
    human: np.ndarray
    axes: np.ndarray
    stand: np.ndarray
    events: tuple[tuple[int, str], ...]
    head: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.robot)

    def window(self, start: int, stop: int) -> Motion:
        return Motion(self.robot[start:stop], self.human[start:stop], self.axes[start:stop],
                      self.stand[start:stop], tuple((f - start, b) for f, b in self.events if start <= f < stop),
                      None if self.head is None else self.head[start:stop])


def from_episode(episode) -> Motion:
    """A recorded :class:`~autoop.data.Episode` (what the scripted operator did)."""
    c = episode.commands
    stand = np.asarray(c.mode) == MODES.index("stand")
    beh = np.asarray(c.behavior)
    events = tuple((int(i), BEHAVIOR_NAMES[int(beh[i])]) for i in np.nonzero(beh)[0])
    return Motion(np.asarray(episode.robot_pose, float), np.asarray(episode.human_pose, float),
                  np.asarray(c.axes, float), stand, events)


def from_rollout(r, visible: np.ndarray | None = None) -> Motion:
    """A closed-loop :class:`~autoop.eval.Rollout`.

    ``visible``: optional ``(10,)`` bool, the channels the robot executes (its capabilities' ``supported``).
    The others read as neutral (0): a person cannot see a channel the robot ignores (g1 has no head
    height), while the model, which does not know the robot, still commands it.
    """
    stand = np.array([m == "stand" for m in r.modes], dtype=bool)
    events = tuple((round(t / DT), b) for t, b in r.behaviors)
    axes = np.asarray(r.axes, float)
    if visible is not None:
        axes = np.where(np.asarray(visible, bool), axes, 0.0)
    head = getattr(r, "head_poses", None)
    return Motion(np.asarray(r.robot_poses, float), np.asarray(r.human_poses, float), axes, stand, events,
                  None if head is None else np.asarray(head, float))


def windows(motion: Motion, seconds: float, stride: float | None = None) -> list[Motion]:
    """Consecutive windows ``seconds`` long every ``stride`` seconds (default: no overlap); a motion
    shorter than one window is returned whole when it is at least half a window long."""
    n = max(1, round(seconds / DT))
    step = max(1, round((stride or seconds) / DT))
    if len(motion) < n:
        return [motion] if len(motion) >= n // 2 else []
    return [motion.window(s, s + n) for s in range(0, len(motion) - n + 1, step)]


def _zyx(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Yaw, pitch, roll (rad) of MuJoCo ``(w, x, y, z)`` quaternions ``(T, 4)`` (normalized here),
    ``R = Rz(yaw) Ry(pitch) Rx(roll)``; the yaw is :func:`interface.yaw_of`'s."""
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    pitch = np.arcsin(np.clip(2.0 * (w * y - x * z), -1.0, 1.0))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return yaw_of(q), pitch, roll


def body_features(m: Motion) -> np.ndarray:
    """The :data:`BODY_FEATURE_NAMES` vector of one window: the executed posture (needs ``m.head``)."""
    if m.head is None:
        raise ValueError("body features need the executed head poses of a simulated rollout (Motion.head); "
                         "this motion has none (a recorded episode, or a rollout cached before they were recorded)")
    head = np.asarray(m.head, dtype=np.float64)
    if head.shape != m.robot.shape:
        raise ValueError(f"Motion.head: expected shape {m.robot.shape} (as robot), got {head.shape}")
    root_q = m.robot[:, 3:]
    ry, rp, rr = _zyx(quat_mul(quat_conj(root_q), head[:, 3:]))  # the head in the root's frame
    _, bp, br = _zyx(root_q)
    sig = np.stack([wrap_angle(ry), rp, rr, head[:, 2], bp, br])
    return np.concatenate([sig.mean(1), sig.std(1), [m.robot[:, 2].std()]])


def features(m: Motion, body: bool = False) -> np.ndarray:
    """The :data:`FEATURE_NAMES` vector of one window; ``body``: followed by :data:`BODY_FEATURE_NAMES`."""
    if len(m) < 2:
        raise ValueError("a window needs at least two frames")
    xy = m.robot[:, :2]
    step = np.linalg.norm(np.diff(xy, axis=0), axis=1)
    speed = step / DT
    yaw = yaw_of(m.robot[:, 3:])
    turn = np.abs(wrap_angle(np.diff(yaw))) / DT
    rel = m.human[:, :2] - xy
    dist = np.linalg.norm(rel, axis=1)
    facing = np.abs(wrap_angle(np.arctan2(rel[:, 1], rel[:, 0]) - yaw))
    path = step.sum()
    minutes = len(m) * DT / 60.0
    counts = dict.fromkeys(VISIBLE_BEHAVIORS, 0)
    for _, b in m.events:
        if b in counts:
            counts[b] += 1
    chans = [CHANNEL_NAMES.index(c) for c in _POSE_CHANNELS]
    out = [
        speed.mean(), speed.std(), np.percentile(speed, 90), turn.mean(), dist.mean(), dist.std(), dist.min(),
        (dist[-1] - dist[0]) / (len(m) * DT), np.degrees(facing.mean()), float(np.mean(facing < np.radians(30))),
        np.linalg.norm(xy[-1] - xy[0]) / path if path > 1e-6 else 0.0, float(m.stand.mean()),
        len(m.events) / minutes,
        *m.axes[:, chans].mean(0), *m.axes[:, chans].std(0),
        *(counts[b] / minutes for b in VISIBLE_BEHAVIORS),
    ]
    if body:
        out += list(body_features(m))
    return np.asarray(out, dtype=np.float64)


def feature_matrix(motions: list[Motion], body: bool = False) -> np.ndarray:
    """One :func:`features` row per window (``body``: with the executed posture's columns after them)."""
    width = len(FEATURE_NAMES) + (len(BODY_FEATURE_NAMES) if body else 0)
    return np.stack([features(m, body) for m in motions]) if motions else np.zeros((0, width))
