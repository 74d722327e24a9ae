"""Operator-conditioned models (issue 18, item 5): the operator id as a condition beside the mood. Two
operators who turn opposite ways in the same situations; a model trained with ``condition_on_operator``
imitates the one it is asked for, and refuses one it never saw."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from autoop.cli.main import main
from autoop.data.store import DatasetWriter
from autoop.errors import AutoOpError, DatasetError
from autoop.model.checkpoint import load_checkpoint
from autoop.model.config import ModelConfig
from autoop.runtime import RuntimeConfig, StreamingPredictor
from autoop.train.config import config_from_dict
from autoop.train.trainer import train
from factories import make_episode
from interface import CommandBatch, UnknownNameError, channel_index, quat_from_yaw
from interface.timing import DT
from model_factories import make_model, one_thread  # noqa: F401

YAW = channel_index("walk.yaw_rate")
SMALL = {"preset": "tiny", "batch_size": 32, "eval_every": 100, "checkpoint_every": 400, "log_every": 50,
         "val_max_windows": 64, "steps": 400, "lr": 3e-3, "command_aug": 0.0, "val_fraction": 0.2}


def _turning(seed: int, operator: str, sign: float):
    """An episode whose operator holds walk.yaw_rate at ``sign`` * 0.7 throughout (the rest random)."""
    ep = make_episode(seed, n=90, mood="happy", operator=operator, extra={"split": "train"})
    axes = np.array(ep.commands.axes)
    axes[:, YAW] = sign * 0.7
    c = ep.commands
    return replace(ep, commands=CommandBatch(c.t, axes, c.mode, c.behavior))


@pytest.fixture(scope="module")
def two_operators(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("ops") / "ds"
    with DatasetWriter(root) as w:
        for i in range(5):  # the same human motion (seed i) for both operators
            w.add(_turning(i, "lefty", +1.0))
            w.add(_turning(i, "righty", -1.0))
    return root


@pytest.fixture(scope="module")
def conditioned(two_operators, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "cond"
    code = main(["train", "--data", str(two_operators), "--out", str(out), "--config",
                 str(_config(tmp_path_factory.mktemp("cfg"))), "--condition-operator", "--quiet", "--threads", "1"])
    assert code == 0
    return out


def _config(folder: Path) -> Path:
    path = folder / "small.json"
    path.write_text(json.dumps(SMALL))
    return path


def _mean_yaw(model, operator: str | None) -> float:
    rt = StreamingPredictor(model, "happy", RuntimeConfig(seed=1, operator=operator, untracked_stand_after=None))
    human = np.concatenate([[1.5, 0.4, 1.6], quat_from_yaw(np.pi)])
    robot = np.concatenate([[0.0, 0.0, 0.3], quat_from_yaw(0.0)])
    return float(np.mean([rt.step(i * DT, robot, human).axes[YAW] for i in range(100)]))


def test_a_conditioned_model_imitates_the_operator_it_is_asked_for(conditioned):
    model, _ = load_checkpoint(conditioned)
    assert model.config.operators == ("lefty", "righty")
    left, right, anyone = _mean_yaw(model, "lefty"), _mean_yaw(model, "righty"), _mean_yaw(model, None)
    assert left > 0.3 and right < -0.3, (left, right)
    assert right < anyone < left  # "any operator" (trained by operator_drop) lies between the two
    with pytest.raises(UnknownNameError, match="lefty"):
        StreamingPredictor(model, "happy", RuntimeConfig(operator="bob"))


def test_the_cli_checks_the_operator_before_any_rollout(conditioned, tmp_path, capsys):
    code = main(["eval", "--checkpoint", str(conditioned), "--as-operator", "bob", "--out", str(tmp_path / "e")])
    assert code == 2
    assert "--as-operator" in capsys.readouterr().err


def test_an_unconditioned_model_refuses_an_operator_and_old_configs_load():
    model = make_model()
    assert model.config.operators == ()
    with pytest.raises(ValueError, match="not conditioned on operators"):
        StreamingPredictor(model, "happy", RuntimeConfig(operator="lefty"))
    old = model.config.to_dict()
    del old["operators"], old["operator_drop"]  # a checkpoint of before this option
    assert ModelConfig.from_dict(old).operators == ()
    cfg = ModelConfig.from_dict({**old, "operators": ["a", "b"]})
    assert cfg.operators == ("a", "b") and cfg.operator_index("b") == 2 and cfg.operator_index(None) == 0
    with pytest.raises(ValueError, match="distinct"):
        ModelConfig(operators=("a", "a"))


def test_operator_rows_change_the_prediction_and_drop_only_in_training():
    model = make_model(operators=("a", "b"), operator_drop=1.0)
    with torch.no_grad():
        model.network.operator_embedding.weight.normal_()
    model.eval()
    h = torch.zeros(1, 15, 8)
    p = torch.zeros(1, 15, 11)
    mood = torch.zeros(1, dtype=torch.int64)

    def plan(row):
        return model.predict(h, p, mood, torch.Generator().manual_seed(0), operator=torch.tensor([row])).commands

    assert not torch.allclose(plan(1), plan(2))
    assert torch.equal(plan(0), model.predict(h, p, mood, torch.Generator().manual_seed(0)).commands)
    with pytest.raises(ValueError, match="rows must lie"):
        plan(3)


def test_conditioning_needs_two_operators(tmp_path):
    root = tmp_path / "one"
    with DatasetWriter(root) as w:
        for i in range(3):
            w.add(_turning(i, "solo", 1.0))
    cfg = config_from_dict({**SMALL, "steps": 2, "condition_on_operator": True})
    with pytest.raises(DatasetError, match="at least two"):
        train(root, tmp_path / "run", cfg, progress=False)
    assert not (tmp_path / "run").exists()


def test_dagger_windows_are_learned_as_the_operator_who_labelled_them(two_operators, tmp_path):
    """A population's DAgger round names each episode's labeller in its summaries; a conditioned model
    learns each label window as that operator, and as "any operator" (row 0) a labeller the training
    episodes lack (the scripted one) or a file that names none."""
    from autoop.data.store import Dataset
    from autoop.hri.dagger import WINDOW_FIELDS, save_windows, window_operators
    from autoop.train.trainer import prepare_data
    from autoop.train.windows import dataset_windows

    w = dataset_windows(Dataset.open(two_operators), [0, 1, 2], 15, 25, stride=10)
    arrays = {f: getattr(w, f) for f in WINDOW_FIELDS}
    arrays["episode"] = np.arange(len(w)) % 3  # the round's job index of each window
    labelled = tmp_path / "round.npz"
    save_windows(labelled, arrays, {"episodes": [{"job": 0, "operator": "righty"}, {"job": 1, "operator": "lefty"},
                                                 {"job": 2, "operator": "scripted-happy"}]})
    unnamed = tmp_path / "unnamed.npz"
    save_windows(unnamed, arrays, {})
    expect = np.array([2, 1, 0])[arrays["episode"]]
    assert list(window_operators(labelled)[:3]) == ["righty", "lefty", "scripted-happy"]
    cfg = config_from_dict({**SMALL, "condition_on_operator": True,
                            "extra_windows": [str(labelled), str(unnamed), str(labelled)]})
    data = prepare_data(two_operators, cfg, cfg.model_config("ours"), seed=0)
    own = len(data.train) - 2 * len(w)
    assert data.operators == ("lefty", "righty")
    assert np.array_equal(data.train_operator[own:own + len(w)], expect)  # the labellers' rows
    assert not data.train_operator[own + len(w):].any()  # the file that names no one: any operator
    assert set(data.train_operator[:own]) == {1, 2}  # the episodes' own operators, as before
    bad = tmp_path / "bad.npz"
    save_windows(bad, arrays, {"episodes": [{"job": 0}]})
    with pytest.raises(AutoOpError, match=r"meta\.episodes"):
        window_operators(bad)
