"""The shipped default checkpoint: it loads, is the paper's model, drives the runtime, says how it was made."""

from __future__ import annotations

import json

import numpy as np
import torch

from autoop.model import default_checkpoint, load_checkpoint
from autoop.runtime import RuntimeConfig, StreamingPredictor
from interface import HIGH, LOW, SCHEMA_VERSION, quat_from_yaw
from interface.timing import DT


def test_shipped_checkpoint_loads_and_is_the_paper_model():
    model, info = load_checkpoint(default_checkpoint())
    assert info["schema_version"] == SCHEMA_VERSION and info["variant"] == "ours"
    cfg = model.config
    assert (cfg.latent_dim, cfg.ff_dim, cfg.num_heads, cfg.num_layers) == (128, 256, 2, 2)
    assert (cfg.past_frames, cfg.future_frames, cfg.diffusion_steps) == (15, 25, 8)
    assert info["steps"] >= 1000


def test_shipped_checkpoint_drives_the_runtime_with_valid_commands():
    torch.set_num_threads(1)
    model, _ = load_checkpoint(default_checkpoint())
    rt = StreamingPredictor(model, "default", RuntimeConfig(seed=0))
    robot = np.concatenate([[0.0, 0.0, 0.38], quat_from_yaw(0.0)])
    for j in range(60):
        human = np.concatenate([[2.0, 0.5 + 0.01 * j, 1.7], quat_from_yaw(np.pi)])
        f = rt.step(j * DT, robot, human)
        assert np.all(f.axes >= LOW) and np.all(f.axes <= HIGH)
    assert rt.stats.plans == 3


def test_shipped_checkpoint_says_how_to_reproduce_it():
    root = default_checkpoint()
    text = (root / "README.md").read_text()
    assert "autoop data collect" in text and "autoop train" in text and "--seed" in text
    info = json.loads((root / "config.json").read_text())
    assert info["data_fingerprint"] in text  # the exact training data, by fingerprint


def _neutral_window(model, bearing: float, n: int):
    """``n`` copies of a window with the person 1.5 m away at ``bearing`` (rad, + left) and neutral sticks."""
    m = model.config.past_frames
    human = np.zeros((n, m, 8), np.float32)
    human[..., 0], human[..., 1], human[..., 2] = 1.5 * np.cos(bearing), 1.5 * np.sin(bearing), 1.65
    human[..., 3:7] = quat_from_yaw(bearing + np.pi)  # facing the robot
    human[..., 7] = 1.0
    return torch.from_numpy(human), torch.zeros(n, m, 11)


def test_shipped_model_looks_at_the_person_from_neutral_sticks():
    """Not a copycat: from a neutral stand (where a closed loop starts) the default-mood model turns its head
    toward the person, to the side the person is on (a model that only repeats its past commands keeps
    head.yaw at ~0 for both; the first shipped model moved it by 0.004)."""
    torch.set_num_threads(1)
    model, _ = load_checkpoint(default_checkpoint())
    model.eval()
    yaw = {}
    for bearing in (-1.0, 1.0):
        human, past = _neutral_window(model, bearing, 16)
        pred = model.predict(human, past, torch.zeros(16, dtype=torch.int64), generator=torch.Generator().manual_seed(0))
        yaw[bearing] = float(pred.commands[:, -1, 4].mean())  # head.yaw at the end of the window
    assert yaw[1.0] - yaw[-1.0] > 0.3, yaw
