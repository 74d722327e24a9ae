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
