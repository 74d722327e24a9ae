"""Where a closed loop departs from its operator's: frames binned by the situation the robot is in.

A policy's FAE is an average over the situations its own driving leads it into. Two policies with the
same reactions can score differently because they spend their time in different situations, and two with
the same occupancy because they react differently in them. This module separates the two on rollouts of
the same human motion (the fidelity benchmark's pairing).

Every frame is put in a *situation bin* by the person's distance from the robot root (m, ground plane) and
the absolute bearing of the person from the robot's heading (deg; 0 ahead, 180 behind):
``DISTANCE_EDGES_M`` x ``BEARING_EDGES_DEG``, 3 x 4 bins. Per bin, over all frames of a set of rollouts
(every frame weighs the same):

- ``share``: fraction of the frames in the bin;
- ``bearing_deg``: mean absolute bearing there (the bin's FAE);
- ``walk``: fraction of those frames in walk mode;
- ``toward``: mean of ``walk.yaw_rate`` (normalized units, +: counter-clockwise) times the sign of the
  signed bearing (+: person on the left), so + is turning toward the person, - away from them;
- ``vx``: mean ``walk.vx`` (normalized units).

The FAE of the pooled frames is the sum over bins of ``share * bearing_deg``, so the gap between two
policies splits exactly into per-bin terms ``share_a * bearing_a - share_b * bearing_b``
(:func:`fae_gap_by_bin`). With rollouts of equal length the pooled FAE is the benchmark's mean over
episodes; a rollout cut short by a fall weighs less here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from autoop.eval.metrics import bearings
from interface import NUM_CHANNELS, ValidationError, channel_index

#: Distance band edges, m: close (< 1.2), conversational (1.2-2.5), far (>= 2.5).
DISTANCE_EDGES_M = (1.2, 2.5)
#: Absolute bearing band edges, deg: ahead (< 30), side (30-90), behind-side (90-150), behind (>= 150).
BEARING_EDGES_DEG = (30.0, 90.0, 150.0)

_YAW = channel_index("walk.yaw_rate")
_VX = channel_index("walk.vx")


def bin_labels() -> list[str]:
    """One label per situation bin, in bin order (distance band major, bearing band minor)."""
    d = [f"<{DISTANCE_EDGES_M[0]:g} m", f"{DISTANCE_EDGES_M[0]:g}-{DISTANCE_EDGES_M[1]:g} m",
         f">={DISTANCE_EDGES_M[1]:g} m"]
    e = (0.0, *BEARING_EDGES_DEG, 180.0)
    b = [f"{e[i]:g}-{e[i + 1]:g} deg" for i in range(len(e) - 1)]
    return [f"{x}, {y}" for x in d for y in b]


@dataclass(frozen=True)
class Situations:
    """Per frame: ``distance_m``, signed ``bearing_deg`` (+: the person on the robot's left) and ``bin``."""

    distance_m: np.ndarray
    bearing_deg: np.ndarray
    bin: np.ndarray


def situations(robot_poses: np.ndarray, human_poses: np.ndarray) -> Situations:
    """The situation of every frame of world-frame ``(T, 7)`` robot root and human head poses."""
    bearing = bearings(robot_poses, human_poses)  # checks both arrays
    d = np.asarray(human_poses, dtype=np.float64)[:, :2] - np.asarray(robot_poses, dtype=np.float64)[:, :2]
    dist = np.hypot(d[:, 0], d[:, 1])
    di = np.searchsorted(DISTANCE_EDGES_M, dist, side="right")
    bi = np.searchsorted(BEARING_EDGES_DEG, np.abs(bearing), side="right")
    return Situations(dist, bearing, di * (len(BEARING_EDGES_DEG) + 1) + bi)


@dataclass(frozen=True)
class Profile:
    """Per-bin statistics of a set of rollouts (module docstring); NaN where a bin holds no frame.

    ``frames``: frames pooled; ``fae_deg``: their mean absolute bearing; ``channel_mean``: ``(10,)`` mean
    command per channel over all frames (normalized units).
    """

    frames: int
    fae_deg: float
    share: np.ndarray
    bearing_deg: np.ndarray
    walk: np.ndarray
    toward: np.ndarray
    vx: np.ndarray
    channel_mean: np.ndarray

    def to_dict(self) -> dict:
        rows = []
        for i, label in enumerate(bin_labels()):
            rows.append({"bin": label, **{k: _num(getattr(self, k)[i])
                                          for k in ("share", "bearing_deg", "walk", "toward", "vx")}})
        return {"frames": self.frames, "fae_deg": self.fae_deg, "bins": rows,
                "channel_mean": [float(x) for x in self.channel_mean]}


def _num(x: float) -> float | None:
    return None if not math.isfinite(float(x)) else float(x)


def profile(runs: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, Sequence[str]]]) -> Profile:
    """The :class:`Profile` of ``runs``: each ``(robot_poses (T, 7), human_poses (T, 7), axes (T, 10),
    modes (T,))`` of one rollout, world frame, normalized commands."""
    if not runs:
        raise ValidationError("runs", 0, "expected at least one rollout")
    sits, axes, walk = [], [], []
    for k, (r, h, commands, m) in enumerate(runs):
        c = np.asarray(commands, dtype=np.float64)
        if c.shape != (len(r), NUM_CHANNELS) or len(m) != len(r):
            raise ValidationError(f"runs[{k}]", f"axes {c.shape}, {len(m)} modes, {len(r)} poses",
                                  f"expected (T, {NUM_CHANNELS}) axes and T modes")
        sits.append(situations(r, h))
        axes.append(c)
        walk.append(np.array([x == "walk" for x in m], dtype=bool))
    b = np.concatenate([s.bin for s in sits])
    bearing = np.concatenate([s.bearing_deg for s in sits])
    a, w = np.concatenate(axes), np.concatenate(walk)
    toward = a[:, _YAW] * np.sign(bearing)
    n_bins = (len(DISTANCE_EDGES_M) + 1) * (len(BEARING_EDGES_DEG) + 1)
    count = np.bincount(b, minlength=n_bins).astype(np.float64)

    def mean(x: np.ndarray) -> np.ndarray:
        with np.errstate(invalid="ignore", divide="ignore"):
            return np.bincount(b, weights=x.astype(np.float64), minlength=n_bins) / count

    return Profile(len(b), float(np.mean(np.abs(bearing))), count / len(b), mean(np.abs(bearing)), mean(w),
                   mean(toward), mean(a[:, _VX]), a.mean(axis=0))


def fae_gap_by_bin(a: Profile, b: Profile) -> np.ndarray:
    """Per bin, ``a``'s FAE contribution minus ``b``'s (deg); the terms sum to ``a.fae_deg - b.fae_deg``."""
    return np.nan_to_num(a.share * a.bearing_deg) - np.nan_to_num(b.share * b.bearing_deg)
