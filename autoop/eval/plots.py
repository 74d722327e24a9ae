"""Pictures of closed-loop rollouts: x-y trajectories of human and robot, and the paper's diversity figure.

All plots are in the world frame, metres, seen from above (x right, y up), written as PNG with matplotlib's
Agg back end.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from autoop.data.episode import Episode, EpisodeMeta, grid_times
from autoop.eval.rollout import Rollout
from interface import NEUTRAL, CommandBatch, quat_from_yaw, yaw_of
from interface.timing import DT


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(plt, fig, path: str | Path) -> Path:
    fig.tight_layout()
    _fit_titles(fig)  # the layout may have narrowed the panels: wrap again if a title outgrew them
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _wrap_to(text, limit_px: float, renderer) -> None:
    """Wrap a title artist at word boundaries (long words, like a checkpoint path, are broken too) until
    its rendered width is at most ``limit_px``."""
    import textwrap

    words = " ".join(text.get_text().split())
    width = len(words)
    while text.get_window_extent(renderer).width > limit_px and width > 8:
        width = max(8, int(width * 0.85))
        text.set_text("\n".join(textwrap.wrap(words, width, break_long_words=True)))


def _fit_titles(fig) -> None:
    """Keep every title inside the figure: the figure's title within the figure's width (a long one used to
    run past both edges), each panel's title within its panel's width (plus a little: the panels' gaps).
    Then let the layout make room for the lines a wrap added."""
    renderer = fig.canvas.get_renderer()
    changed = False
    if fig._suptitle is not None and fig._suptitle.get_text():  # no public getter for the artist
        before = fig._suptitle.get_text()
        _wrap_to(fig._suptitle, 0.96 * fig.bbox.width, renderer)
        changed |= fig._suptitle.get_text() != before
    for ax in fig.axes:
        if ax.get_title():
            before = ax.title.get_text()
            _wrap_to(ax.title, min(1.1 * ax.bbox.width, 0.96 * fig.bbox.width), renderer)
            changed |= ax.title.get_text() != before
    if changed:
        fig.tight_layout()


def _robot_marker(ax, pose: np.ndarray, color: str, size: float = 0.25) -> None:
    """A trapezoid at the robot pose, wide side at the back (as the paper's figure)."""
    yaw = float(yaw_of(pose[3:]))
    c, s = np.cos(yaw), np.sin(yaw)
    local = np.array([[size, 0.5 * size], [size, -0.5 * size], [-0.6 * size, -size], [-0.6 * size, size]]) * 0.6
    pts = np.column_stack([pose[0] + c * local[:, 0] - s * local[:, 1], pose[1] + s * local[:, 0] + c * local[:, 1]])
    ax.fill(pts[:, 0], pts[:, 1], color=color, alpha=0.9, zorder=5)


def plot_trajectories(rollouts: Sequence[Rollout], path: str | Path, title: str = "") -> Path:
    """One panel per rollout: the human's (dashed) and the robot's x-y paths, start markers, falls marked.
    Written to ``path`` (PNG); every title lies inside the figure (:func:`trajectories_figure`)."""
    return _save(_plt(), trajectories_figure(rollouts, title), path)


def trajectories_figure(rollouts: Sequence[Rollout], title: str = ""):
    """The figure of :func:`plot_trajectories`, laid out, not yet saved (the caller closes it). The figure's
    and the panels' titles are wrapped to fit (a one-panel figure is 4.2 in wide: its title used to be
    cut off at both edges); the robot's legend names its policy by the last part of its path."""
    plt = _plt()
    n = max(1, len(rollouts))
    cols = min(n, 3)
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 4.0 * rows), squeeze=False)
    for ax, r in zip(axes.ravel(), rollouts):
        h, p = r.human_poses, r.robot_poses
        ax.plot(h[:, 0], h[:, 1], "--", color="tab:orange", lw=1.2, label="human")
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:blue", lw=1.5, label=f"robot ({Path(r.policy).name or r.policy})")
        ax.plot(h[0, 0], h[0, 1], "*", color="black", ms=10)
        _robot_marker(ax, p[0], "black")
        if r.fell:
            ax.plot(p[-1, 0], p[-1, 1], "x", color="red", ms=10, mew=2, label="fall")
        m = r.metrics()
        ax.set_title(f"{r.mood}, seed {r.seed}: FAE {m['fae_deg']:.0f} deg, TE {m['te_m']:.2f} m", fontsize=9)
        ax.set_aspect("equal")
        ax.grid(alpha=0.3)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
    for ax in axes.ravel()[len(rollouts):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    _fit_titles(fig)
    return fig


def static_human_episode(mood: str, seconds: float, human_xy: tuple[float, float] = (2.0, 0.0),
                         head_height: float = 1.7, robot_yaw: float = 0.0) -> Episode:
    """A made-up episode for the diversity figure: the robot starts at the origin facing ``robot_yaw``, the
    person stands still at ``human_xy`` facing the robot, always tracked."""
    n = max(1, round(seconds / DT))
    face = np.arctan2(-human_xy[1], -human_xy[0])
    human = np.tile(np.concatenate([[human_xy[0], human_xy[1], head_height], quat_from_yaw(face)]), (n, 1))
    robot = np.tile(np.concatenate([[0.0, 0.0, 0.0], quat_from_yaw(robot_yaw)]), (n, 1))
    commands = CommandBatch(grid_times(0.0, n), np.tile(NEUTRAL, (n, 1)), np.ones(n, np.int8), np.zeros(n, np.int16))
    return Episode(EpisodeMeta(mood, source="diversity"), human, robot, np.ones(n, dtype=bool), commands)


def plot_diversity(rollouts: Sequence[Rollout], path: str | Path, title: str = "") -> Path:
    """The paper's diversity figure: K rollouts from the same start with a fixed human, x-y paths overlaid."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(5.5, 5.0))
    colors = plt.cm.viridis(np.linspace(0, 1, max(len(rollouts), 1)))
    for r, c in zip(rollouts, colors):
        p = r.robot_poses
        ax.plot(p[:, 0], p[:, 1], "-", color=c, lw=1.4, alpha=0.9, label=f"seed {r.seed}")
        _robot_marker(ax, p[-1], c, size=0.15)
    if rollouts:
        h = rollouts[0].human_poses[0]
        ax.plot(h[0], h[1], "*", color="black", ms=16, label="human")
        _robot_marker(ax, rollouts[0].robot_poses[0], "black")
    ax.set_aspect("equal")
    ax.grid(alpha=0.3)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(fontsize=7, loc="best", ncol=2)
    ax.set_title(title or "same start, fixed human, different seeds", fontsize=10)
    return _save(plt, fig, path)
