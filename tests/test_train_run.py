"""Training runs end to end: the CLI writes a checkpoint, history and loss curve; runs resume exactly
(after more steps are asked for, or after Ctrl-C); other data or settings into a run are refused."""

from __future__ import annotations

import json
import math
import os
import signal
from dataclasses import replace
from pathlib import Path

import pytest
import torch
from safetensors.torch import load_file

from autoop.cli.main import main
from autoop.data.store import DatasetWriter
from autoop.model.checkpoint import load_checkpoint
from autoop.train.config import ConfigError, config_from_dict, load_train_config, train_preset
from autoop.train.trainer import train
from factories import make_episode

SMALL = {"preset": "tiny", "batch_size": 16, "eval_every": 4, "checkpoint_every": 4, "log_every": 2,
         "val_max_windows": 32}


def _dataset(root: Path, extra_episode: bool = False) -> Path:
    with DatasetWriter(root) as writer:
        for i in range(4):
            writer.add(make_episode(i, n=70, mood="happy", extra={"split": "train"}))
        writer.add(make_episode(9, n=70, mood="happy", extra={"split": "test"}))
        if extra_episode:
            writer.add(make_episode(11, n=70, mood="happy", extra={"split": "train"}))
    return root


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    return _dataset(tmp_path_factory.mktemp("train") / "ds")


@pytest.fixture(scope="module")
def config_file(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "small.json"
    path.write_text(json.dumps(SMALL))
    return path


def _cli(data: Path, out: Path, config: Path, *more: str) -> int:
    return main(["train", "--data", str(data), "--out", str(out), "--config", str(config), "--quiet", *more])


def _tensors(run: Path) -> dict[str, torch.Tensor]:
    state = load_file(str(run / "train_state.safetensors"))
    state.update({f"checkpoint/{k}": v for k, v in load_file(str(run / "model.safetensors")).items()})
    return state


def _assert_same(a: Path, b: Path) -> None:
    ta, tb = _tensors(a), _tensors(b)
    assert ta.keys() == tb.keys()
    for k in ta:
        assert torch.equal(ta[k], tb[k]), k


@pytest.fixture(scope="module")
def straight(data, config_file, tmp_path_factory) -> Path:
    """10 steps in one go: the reference the resumed runs must reach."""
    run = tmp_path_factory.mktemp("runs") / "straight"
    assert _cli(data, run, config_file, "--steps", "10") == 0
    return run


def test_cli_run_writes_checkpoint_history_and_curve(data, config_file, straight, capsys):
    for name in ("model.safetensors", "config.json", "train_state.safetensors", "train_state.json",
                 "history.json", "loss_curve.png"):
        assert (straight / name).is_file(), name
    assert not [p for p in straight.iterdir() if p.name.startswith(".tmp-")]
    history = json.loads((straight / "history.json").read_text())
    assert [p["step"] for p in history["train"]] == [2, 4, 6, 8, 10]
    assert [p["step"] for p in history["val"]] == [4, 8, 10]  # every 4 steps and at the end
    assert all(set(p) == {"step", "total", "continuous", "behavior", "mode"} for p in history["val"])
    model, info = load_checkpoint(straight)
    assert info["steps"] == 10 and info["seed"] == 0 and info["variant"] == "ours"
    assert info["data_fingerprint"].startswith("sha256:")
    assert info["extra"]["split"]["test"] == [4] and len(info["extra"]["split"]["val"]) == 1
    assert (straight / "loss_curve.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # the checkpoint holds the EMA weights, not the raw ones
    raw = load_file(str(straight / "train_state.safetensors"))
    name = next(k for k in model.state_dict() if "weight" in k)
    assert torch.equal(model.state_dict()[name], raw[f"ema/{name}"])
    assert not torch.equal(raw[f"ema/{name}"], raw[f"model/{name}"])
    # asking again for the same steps does nothing
    before = (straight / "train_state.json").read_bytes()
    capsys.readouterr()
    assert _cli(data, straight, config_file, "--steps", "10") == 0
    assert "already trained to step 10" in capsys.readouterr().out
    assert (straight / "train_state.json").read_bytes() == before


def test_more_steps_continue_to_the_same_weights(data, config_file, straight, tmp_path):
    run = tmp_path / "run"
    assert _cli(data, run, config_file, "--steps", "6") == 0
    assert json.loads((run / "train_state.json").read_text())["step"] == 6
    assert _cli(data, run, config_file, "--steps", "10") == 0
    _assert_same(run, straight)
    hist = json.loads((run / "history.json").read_text())
    assert [p["step"] for p in hist["train"]] == [2, 4, 6, 8, 10]


def test_ctrl_c_saves_and_the_same_command_resumes(data, straight, tmp_path, capsys):
    run = tmp_path / "run"
    config = replace(config_from_dict(SMALL), steps=10)

    def interrupt(step: int, losses: dict) -> None:
        assert all(math.isfinite(v) for v in losses.values())
        if step == 3:
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        train(data, run, config, progress=False, on_step=interrupt)
    assert "interrupted at step 3" in capsys.readouterr().err
    assert json.loads((run / "train_state.json").read_text())["step"] == 3
    result = train(data, run, config, progress=False)
    assert result.start_step == 3 and result.step == 10
    _assert_same(run, straight)
    hist = json.loads((run / "history.json").read_text())
    ref = json.loads((straight / "history.json").read_text())
    assert hist == ref  # even the averaged training losses across the interrupt


def test_mismatched_resume_is_refused(data, config_file, straight, tmp_path, capsys):
    before = {p.name: p.read_bytes() for p in straight.iterdir() if p.is_file()}
    capsys.readouterr()
    assert _cli(data, straight, config_file, "--steps", "12", "--seed", "1") == 2
    err = capsys.readouterr().err
    assert "other data or settings" in err and "seed 0 -> 1" in err
    other = _dataset(tmp_path / "ds2", extra_episode=True)
    assert _cli(other, straight, config_file, "--steps", "12") == 2
    assert "data_fingerprint differs" in capsys.readouterr().err
    changed = tmp_path / "lr.json"
    changed.write_text(json.dumps(dict(SMALL, lr=3e-4)))
    assert _cli(data, straight, changed, "--steps", "12") == 2
    assert "train_config.lr 0.0005 -> 0.0003" in capsys.readouterr().err
    assert _cli(data, straight, config_file, "--steps", "12", "--variant", "transformer") == 2
    assert {p.name: p.read_bytes() for p in straight.iterdir() if p.is_file()} == before


def test_a_run_saved_before_a_model_field_existed_resumes_at_that_fields_old_value(data, config_file, straight,
                                                                                 tmp_path):
    """A run whose training state predates a model field (``ADDED_LATER``: here ``sampler_variance``) resumes
    under a config that leaves the field at its old value, and reaches the uninterrupted run's weights;
    another value of the field is still refused."""
    run = tmp_path / "run"
    assert _cli(data, run, config_file, "--steps", "6") == 0
    state = run / "train_state.json"
    record = json.loads(state.read_text())
    assert record["identity"]["model_config"].pop("sampler_variance") == "posterior"
    state.write_text(json.dumps(record))
    changed = tmp_path / "beta.json"
    changed.write_text(json.dumps(dict(SMALL, model_overrides={"sampler_variance": "beta"})))
    assert _cli(data, run, changed, "--steps", "10") == 2
    assert _cli(data, run, config_file, "--steps", "10") == 0
    _assert_same(run, straight)


def test_clear_errors_and_nothing_written(data, config_file, tmp_path, capsys):
    run = tmp_path / "run"
    assert _cli(tmp_path / "nope", run, config_file) == 2
    assert "no such dataset directory" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    assert _cli(data, run, bad) == 2
    assert "corrupt JSON" in capsys.readouterr().err
    bad.write_text(json.dumps({"preset": "tiny", "learning_rate": 1.0}))
    assert _cli(data, run, bad) == 2
    assert "unknown key(s) learning_rate" in capsys.readouterr().err
    assert _cli(data, run, tmp_path / "missing.json") == 2
    assert "neither a training preset" in capsys.readouterr().err
    assert _cli(data, run, config_file, "--variant", "nonsense") == 2
    assert "unknown variant 'nonsense'; known variants: ours, transformer" in capsys.readouterr().err
    with DatasetWriter(tmp_path / "sad") as writer:  # a nod: not a behavior the sad operator uses
        writer.add(make_episode(1, n=70, mood="sad"))
    assert _cli(tmp_path / "sad", run, config_file) == 2
    assert "behavior 'nod' near frame" in capsys.readouterr().err
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "notes.txt").write_text("mine")
    assert _cli(data, tmp_path / "full", config_file) == 2
    assert "holds no training state" in capsys.readouterr().err
    assert not run.exists()


def test_config_presets_and_overrides(tmp_path):
    assert train_preset("default").batch_size == 128 and train_preset("default").lr == 5e-4
    assert train_preset("default").ema_decay == 0.999 and train_preset("default").height_aug == 0.3
    paper = load_train_config("paper")  # the paper's stated lr, no perturbation, CAMDM-style masking
    assert paper.lr == 1e-4 and paper.command_aug == 0 and paper.model_config("ours").cond_mask_prob == 0.1
    assert paper.model_config("ours").latent_dim == 128 and paper.batch_size == 128
    cos = config_from_dict({"lr": 1e-3, "lr_schedule": "cosine", "steps": 100})
    assert cos.lr_at(1) == pytest.approx(1e-3) and cos.lr_at(51) == pytest.approx(5e-4) and cos.lr_at(100) < 1e-6
    assert train_preset("default").lr_at(5999) == 5e-4
    with pytest.raises(ConfigError, match="lr_schedule"):
        config_from_dict({"lr_schedule": "linear"})
    tiny = load_train_config("tiny")
    assert tiny.model_config("ours").latent_dim < train_preset("default").model_config("ours").latent_dim
    path = tmp_path / "c.json"
    path.write_text(json.dumps({"preset": "tiny", "steps": 7, "model_overrides": {"guidance": 2.0}}))
    cfg = load_train_config(str(path))
    assert cfg.steps == 7 and cfg.model_config("ours50").guidance == 2.0
    assert cfg.model_config("ours50").future_frames == 50
    with pytest.raises(ConfigError, match="unknown model config field"):
        config_from_dict({"model_overrides": {"width": 3}})
    for field in ("prior_step", "prior_heads", "prior_channels"):  # set after training, with their prior
        with pytest.raises(ConfigError, match=f"unknown model config field.*{field}"):
            config_from_dict({"model_overrides": {field: None}})
    with pytest.raises(ConfigError, match="batch_size"):
        config_from_dict({"batch_size": 0})
    with pytest.raises(ConfigError, match="unknown training preset"):
        config_from_dict({"preset": "huge"})
