"""Seeded builders of valid test data shared by the test modules (episodes, CSV logs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from autoop.data.csv_log import write_csv_log
from autoop.data.episode import Episode, EpisodeMeta, grid_times
from interface import CommandBatch, quat_from_yaw
from interface.behaviors import behavior
from interface.channels import CHANNELS, NUM_CHANNELS
from interface.modes import MODES

WALK, STAND = MODES.index("walk"), MODES.index("stand")
NOD, DANCE = behavior("nod").id, behavior("dance").id


def make_episode(rng_seed: int, n: int = 80, mood: str = "happy", start: float = 10.0, **meta) -> Episode:
    """A synthetic but valid episode: unit quaternions, axes in range (boundaries included), walk then stand,
    legal behavior events (nod in walk and stand, dance in stand), untracked frames holding the last pose."""
    seed = rng_seed
    rng = np.random.default_rng(seed)

    def quats() -> np.ndarray:
        q = rng.normal(size=(n, 4))
        return q / np.linalg.norm(q, axis=1, keepdims=True)

    human = np.empty((n, 7))
    human[:, :3] = np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0) + [2.0, -1.0, 1.6]
    human[:, 3:] = quats()
    tracked = rng.random(n) > 0.2
    tracked[0] = True
    for k in range(1, n):
        if not tracked[k]:
            human[k] = human[k - 1]
    robot = np.empty((n, 7))
    robot[:, :3] = np.cumsum(rng.normal(scale=0.02, size=(n, 3)), axis=0)
    robot[:, 3:] = quats()
    axes = rng.uniform(-1.0, 1.0, size=(n, NUM_CHANNELS))
    for i, c in enumerate(CHANNELS):
        if c.kind == "trigger":  # gait.energy in [0, 1]
            axes[:, i] = rng.uniform(0.0, 1.0, size=n)
    if n > 2:
        axes[1, :] = [c.high for c in CHANNELS]
        axes[2, :] = [c.low for c in CHANNELS]
    mode = np.zeros(n, dtype=np.int8)
    mode[n // 2:] = STAND
    beh = np.zeros(n, dtype=np.int16)
    if n >= 20:
        beh[3] = NOD  # walk
        beh[n // 2 + 1] = NOD  # stand
        beh[n - 4] = DANCE  # stand only
    commands = CommandBatch(grid_times(start, n), axes, mode, beh)
    fields = dict(mood=mood, embodiment="sim-dog", operator=f"op{seed % 3}", participant=f"p{seed}",
                  source="sim", seed=seed, extra={"seed_note": seed, "nested": {"k": [1, 2.5, "x"]}})
    fields.update(meta)
    return Episode(EpisodeMeta(**fields), human, robot, tracked, commands)



def make_log(path: Path, n: int = 400, seed: int = 0, **overrides) -> dict:
    """A jittered ~110 Hz log of known smooth signals: x = 0.3 t, yaw = 0.5 t, walk.vx = 0.2 + 0.1 t."""
    rng = np.random.default_rng(seed)
    t = 5.0 + np.cumsum(rng.uniform(0.005, 0.013, n))
    s = t - t[0]
    human = np.zeros((n, 7))
    human[:, 0] = 2.0 + 0.3 * s
    human[:, 1] = -1.0
    human[:, 2] = 1.7
    human[:, 3:] = quat_from_yaw(0.5 * s)
    robot = np.zeros((n, 7))
    robot[:, 0] = 0.1 * s
    robot[:, 2] = 0.35
    robot[:, 3:] = quat_from_yaw(-0.2 * s)
    axes = np.zeros((n, 10))
    axes[:, 0] = 0.2 + 0.1 * s
    axes[:, 9] = 0.5
    mode = np.zeros(n, dtype=int)
    mode[n // 2:] = 1
    behaviors = np.zeros(n, dtype=int)
    behaviors[n // 4] = 4  # nod, in walk
    behaviors[3 * n // 4] = 1  # dance, in stand
    tracked = np.ones(n, dtype=bool)
    data = dict(t=t, human_pose=human, robot_pose=robot, axes=axes, modes=mode, behaviors=behaviors,
                human_tracked=tracked, mood="happy")
    data.update(overrides)
    write_csv_log(path, **data)
    return data
