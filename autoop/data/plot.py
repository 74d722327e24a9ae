"""``autoop data plot``: pictures of a dataset, per mood, as PNG files (matplotlib, no display needed).

Files: ``trajectories.png`` (x-y paths of person and robot, one panel per mood), ``channels.png``
(histograms of the 10 channels per mood), ``behaviors.png`` (events per minute per behavior and mood),
``distance.png`` and ``facing.png`` (distributions of the person-robot ground distance and of the facing
angle: the angle between the robot's forward direction and the direction to the person). Only tracked
frames count in the distance and facing plots.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from autoop.data.episode import Episode
from autoop.data.store import Dataset
from interface import BEHAVIOR_NAMES, CHANNEL_NAMES, MOODS, to_heading_frame


def episodes_by_mood(ds: Dataset) -> dict[str, list[Episode]]:
    """Every episode of the dataset outside quarantine, loaded once, grouped by mood (moods without episodes
    left out)."""
    out: dict[str, list[Episode]] = {}
    for i in ds.usable:
        out.setdefault(ds.episodes[i].meta.mood, []).append(ds.episode(i))
    return {m: out[m] for m in MOODS if m in out}


def mood_stats(per: dict[str, list[Episode]]) -> dict[str, dict[str, Any]]:
    """Per-mood numbers that tell the moods apart (tracked frames only for the person-relative ones)."""
    out: dict[str, dict[str, Any]] = {}
    for mood, eps in per.items():
        dist, facing, speed, pitch, events, seconds, walk = [], [], [], [], 0, 0.0, []
        for ep in eps:
            local = to_heading_frame(ep.human_pose.astype(np.float64), ep.robot_pose.astype(np.float64))
            tr = ep.human_tracked
            dist.append(np.hypot(local[tr, 0], local[tr, 1]))
            facing.append(np.degrees(np.abs(np.arctan2(local[tr, 1], local[tr, 0]))))
            xy = ep.robot_pose[:, :2].astype(np.float64)
            speed.append(np.linalg.norm(np.diff(xy, axis=0), axis=1) / (1.0 / ep.fps))
            pitch.append(ep.commands.axes[:, CHANNEL_NAMES.index("head.pitch")])
            events += int((ep.commands.behavior > 0).sum())
            seconds += ep.duration
            walk.append(ep.commands.mode == 0)
        cat = np.concatenate
        out[mood] = {
            "episodes": len(eps),
            "minutes": seconds / 60.0,
            "mean_distance_m": float(np.mean(cat(dist))),
            "mean_facing_angle_deg": float(np.mean(cat(facing))),
            "mean_head_pitch": float(np.mean(cat(pitch))),
            "mean_speed_m_s": float(np.mean(cat(speed))),
            "walk_fraction": float(np.mean(cat(walk))),
            "behaviors_per_minute": events / (seconds / 60.0),
        }
    return out


def plot_dataset(per: dict[str, list[Episode]], out: str | Path) -> list[Path]:
    """Write the PNG files from :func:`episodes_by_mood`; returns their paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    moods = list(per)
    files = []

    fig, axes = plt.subplots(1, len(moods), figsize=(4 * len(moods), 4), squeeze=False)
    for ax, m in zip(axes[0], moods):
        for ep in per[m]:
            ax.plot(ep.human_pose[:, 0], ep.human_pose[:, 1], color="tab:red", lw=0.6, alpha=0.6)
            ax.plot(ep.robot_pose[:, 0], ep.robot_pose[:, 1], color="tab:blue", lw=0.8, alpha=0.8)
        ax.set_title(m)
        ax.set_aspect("equal")
        ax.set_xlim(-4, 4)
        ax.set_ylim(-4, 4)
        ax.plot([-3, 3, 3, -3, -3], [-3, -3, 3, 3, -3], color="0.6", lw=0.8, ls="--")
    axes[0][0].legend(["person (head)", "robot"], loc="lower left", fontsize=7)
    files.append(_save(fig, out / "trajectories.png"))

    fig, axes = plt.subplots(2, 5, figsize=(18, 6))
    for k, name in enumerate(CHANNEL_NAMES):
        ax = axes[k // 5][k % 5]
        for m in moods:
            vals = np.concatenate([ep.commands.axes[:, k] for ep in per[m]])
            ax.hist(vals, bins=40, range=(-1, 1), histtype="step", density=True, label=m)
        ax.set_title(name, fontsize=9)
    axes[0][0].legend(fontsize=7)
    files.append(_save(fig, out / "channels.png"))

    fig, ax = plt.subplots(figsize=(12, 4))
    width = 0.8 / max(len(moods), 1)
    for j, m in enumerate(moods):
        minutes = sum(ep.duration for ep in per[m]) / 60.0
        counts = np.bincount(np.concatenate([ep.commands.behavior for ep in per[m]]), minlength=len(BEHAVIOR_NAMES))
        ax.bar(np.arange(1, len(BEHAVIOR_NAMES)) + j * width, counts[1:] / minutes, width, label=m)
    ax.set_xticks(np.arange(1, len(BEHAVIOR_NAMES)) + 0.4 - width / 2)
    ax.set_xticklabels(BEHAVIOR_NAMES[1:], rotation=45, ha="right", fontsize=8)
    ax.set_ylabel("events per minute")
    ax.legend(fontsize=8)
    files.append(_save(fig, out / "behaviors.png"))

    for name, fn, label, rng in (
        ("distance", lambda loc: np.hypot(loc[:, 0], loc[:, 1]), "person-robot distance (m)", (0, 6)),
        ("facing", lambda loc: np.degrees(np.abs(np.arctan2(loc[:, 1], loc[:, 0]))), "facing angle (deg)", (0, 180)),
    ):
        fig, ax = plt.subplots(figsize=(6, 4))
        for m in moods:
            vals = []
            for ep in per[m]:
                loc = to_heading_frame(ep.human_pose.astype(np.float64), ep.robot_pose.astype(np.float64))
                vals.append(fn(loc[ep.human_tracked]))
            ax.hist(np.concatenate(vals), bins=40, range=rng, histtype="step", density=True, label=m)
        ax.set_xlabel(label)
        ax.legend(fontsize=8)
        files.append(_save(fig, out / f"{name}.png"))
    return files


def _save(fig, path: Path) -> Path:
    from autoop.atomic import atomic_path

    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=90, format="png")
    import matplotlib.pyplot as plt

    plt.close(fig)
    return path
