"""The columns of an AutoOp dataset in the LeRobotDataset v3 layout, and their statistics.

Every parquet column is declared here with its dtype and shape, as LeRobot's ``meta/info.json``
``features`` wants them. Poses are world-frame ``(x, y, z, qw, qx, qy, qz)``; ``action.axes`` are the
normalized interface channels; ``action.mode`` is the mode code (0 walk, 1 stand); ``action.behavior``
the behavior id of an event on that frame (0 none); ``capture_time`` the session clock (s), while
``timestamp`` is ``frame_index / fps`` as LeRobot's own writer stores it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import pyarrow as pa

from interface import BEHAVIOR_NAMES, CHANNEL_NAMES, MODES, POSE_FIELDS


@dataclass(frozen=True)
class Feature:
    name: str
    dtype: str  # LeRobot dtype name: float32, float64, int64, bool
    shape: tuple[int, ...]
    names: list[str] | None = None

    def info(self) -> dict[str, Any]:
        return {"dtype": self.dtype, "shape": list(self.shape), "names": self.names}

    def arrow_type(self) -> pa.DataType:
        base = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}[self.dtype]
        return pa.list_(base, self.shape[0]) if self.shape[0] > 1 else base

    @property
    def numpy_dtype(self) -> np.dtype:
        return np.dtype({"float32": np.float32, "float64": np.float64, "int64": np.int64, "bool": np.bool_}[self.dtype])


DEFAULT_FEATURES: tuple[Feature, ...] = (
    Feature("timestamp", "float32", (1,)),
    Feature("frame_index", "int64", (1,)),
    Feature("episode_index", "int64", (1,)),
    Feature("index", "int64", (1,)),
    Feature("task_index", "int64", (1,)),
)

AUTOOP_FEATURES: tuple[Feature, ...] = (
    Feature("observation.human_pose", "float32", (7,), list(POSE_FIELDS)),
    Feature("observation.robot_pose", "float32", (7,), list(POSE_FIELDS)),
    Feature("observation.human_tracked", "bool", (1,)),
    Feature("action.axes", "float32", (len(CHANNEL_NAMES),), list(CHANNEL_NAMES)),
    Feature("action.mode", "int64", (1,), list(MODES)),
    Feature("action.behavior", "int64", (1,), list(BEHAVIOR_NAMES)),
    Feature("capture_time", "float64", (1,)),
)

FEATURES: tuple[Feature, ...] = DEFAULT_FEATURES + AUTOOP_FEATURES
FEATURES_BY_NAME: dict[str, Feature] = {f.name: f for f in FEATURES}

STAT_NAMES: tuple[str, ...] = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")
_QUANTILES = {"q01": 0.01, "q10": 0.10, "q50": 0.50, "q90": 0.90, "q99": 0.99}


def arrow_schema() -> pa.Schema:
    return pa.schema([pa.field(f.name, f.arrow_type(), nullable=False) for f in FEATURES])


def feature_stats(values: np.ndarray) -> dict[str, list[float]]:
    """Per-dimension statistics of ``values (n, d)`` (LeRobot's stats keys)."""
    x = np.asarray(values, dtype=np.float64).reshape(values.shape[0], -1)
    stats: dict[str, list[float]] = {
        "min": x.min(axis=0).tolist(),
        "max": x.max(axis=0).tolist(),
        "mean": x.mean(axis=0).tolist(),
        "std": x.std(axis=0).tolist(),
        "count": [int(x.shape[0])],
    }
    for key, q in _QUANTILES.items():
        stats[key] = np.quantile(x, q, axis=0).tolist()
    return stats


def aggregate_stats(per_episode: list[dict[str, list[float]]]) -> dict[str, list[float]]:
    """Combine per-episode stats of one feature.

    min, max, mean, std and count are exact (pooled mean and variance). Quantiles are the
    count-weighted mean of the per-episode quantiles, an approximation (as LeRobot aggregates them),
    so that appending an episode never needs to re-read the data already written.
    """
    counts = np.array([s["count"][0] for s in per_episode], dtype=np.float64)
    total = counts.sum()
    w = counts / total
    means = np.array([s["mean"] for s in per_episode])
    stds = np.array([s["std"] for s in per_episode])
    mean = (w[:, None] * means).sum(axis=0)
    var = (w[:, None] * (stds**2 + (means - mean) ** 2)).sum(axis=0)
    out: dict[str, list[float]] = {
        "min": np.min([s["min"] for s in per_episode], axis=0).tolist(),
        "max": np.max([s["max"] for s in per_episode], axis=0).tolist(),
        "mean": mean.tolist(),
        "std": np.sqrt(np.maximum(var, 0.0)).tolist(),
        "count": [int(total)],
    }
    for key in _QUANTILES:
        out[key] = (w[:, None] * np.array([s[key] for s in per_episode])).sum(axis=0).tolist()
    return out
