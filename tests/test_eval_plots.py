"""The trajectory figures (``trajectories_*.png`` of `autoop eval --plots` and the demo): every title lies
inside the figure (issue 20: a one-panel figure's title was cut off at both edges)."""

from __future__ import annotations

import numpy as np
import pytest

from autoop.eval import plots  # its figures use matplotlib's Agg back end
from autoop.eval.rollout import Rollout
from interface import quat_from_yaw

MOODS = ("default", "happy", "sad", "angry", "shy")
#: The demo's title (autoop/demo.py), and one naming a checkpoint by a long path.
DEMO_TITLE = "model on bdx: the first episode of each mood, seed 0"
LONG_TITLE = "/work/runs/a-long-experiment-name/checkpoints/step-000120000-of-the-longest-run on g1, seed 0"


def _rollout(mood: str, seed: int, policy: str) -> Rollout:
    n = 200
    t = np.linspace(0.0, 1.0, n)
    human = np.zeros((n, 7))
    human[:, 0], human[:, 1], human[:, 3:] = 2.0 + t, np.sin(3 * t), quat_from_yaw(0.0)
    robot = np.zeros((n, 7))
    robot[:, 0], robot[:, 1], robot[:, 3:] = t, 0.5 * np.sin(3 * t), quat_from_yaw(0.0)
    return Rollout(mood, policy, seed, robot, human, np.ones(n, bool), np.zeros((n, 10)), ("walk",) * n, (),
                   False, None, 0.0, 0.0, {})


def _outside(fig, artist) -> bool:
    bb = artist.get_window_extent(fig.canvas.get_renderer())
    f = fig.bbox
    return bb.x0 < f.x0 or bb.x1 > f.x1 or bb.y0 < f.y0 or bb.y1 > f.y1


LONG_POLICY = "/work/runs/a-long-experiment-name/checkpoints/step-000120000-of-the-longest-run"


@pytest.mark.parametrize(("panels", "title", "policy"), [
    (1, DEMO_TITLE, "/work/runs/x/checkpoints/default"),  # the demo's figure: one mood, 4.2 in wide
    (1, LONG_TITLE, LONG_POLICY),
    (2, DEMO_TITLE, "scripted"),
    (5, LONG_TITLE, LONG_POLICY),
])
def test_every_title_of_a_trajectory_figure_lies_inside_it(tmp_path, panels, title, policy):
    import matplotlib.image as mpimg
    import matplotlib.pyplot as plt

    fig = plots.trajectories_figure([_rollout(m, 0, policy) for m in MOODS[:panels]], title)
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    png = plots._save(plt, fig, tmp_path / f"trajectories_{panels}.png")  # what plot_trajectories does
    FigureCanvasAgg(fig)  # pyplot's close took the figure's canvas; the layout stays as saved
    # the PNG is the figure (no bbox_inches cropping): what lies outside the figure is not in the file
    h, w = mpimg.imread(png).shape[:2]
    assert (w, h) == (round(fig.get_figwidth() * 110), round(fig.get_figheight() * 110))  # _save's dpi
    sup = fig._suptitle
    assert " ".join(sup.get_text().split()).replace(" ", "") == title.replace(" ", "")  # wrapped, not cut
    probe = fig.text(0.5, 0.5, title, fontsize=sup.get_fontsize())
    needs_wrap = probe.get_window_extent(fig.canvas.get_renderer()).width > fig.bbox.width
    probe.remove()
    if panels == 1:
        assert needs_wrap  # on one line the title would run past the figure's edges (the bug)
    assert ("\n" in sup.get_text()) == needs_wrap  # wrapped where needed only
    artists = [sup] + [ax.title for ax in fig.axes if ax.get_title()]
    artists += [t for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    assert [a.get_text() for a in artists if _outside(fig, a)] == []
    # the wrapped title does not overlap the panels' titles below it
    renderer = fig.canvas.get_renderer()
    top = min(ax.title.get_window_extent(renderer).y1 for ax in fig.axes if ax.get_title())
    assert sup.get_window_extent(renderer).y0 >= top - 1.0


def test_plot_trajectories_writes_the_png(tmp_path):
    path = plots.plot_trajectories([_rollout("default", 0, "scripted")], tmp_path / "t.png", DEMO_TITLE)
    assert path.stat().st_size > 1000
