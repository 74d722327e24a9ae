"""DAgger with a scripted operator as the expert (or a population's): take-over, a labelled round, training on it."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest
import torch

import embodiments
from autoop.cli.main import main
from autoop.data.store import DatasetWriter
from autoop.errors import AutoOpError
from autoop.hri.collect import CollectConfig
from autoop.hri.dagger import WINDOW_FIELDS, DaggerConfig, collect_round, load_windows, save_windows
from autoop.hri.operator import OperatorStyle, ScriptedOperator
from autoop.model import default_checkpoint
from autoop.model.checkpoint import load_checkpoint
from autoop.train.config import config_from_dict
from autoop.train.trainer import prepare_data, train
from factories import make_episode
from interface import CHANNEL_NAMES, channel_index, mood_index

CK = str(default_checkpoint())


def test_an_operator_that_takes_over_continues_from_the_executed_sticks():
    robot = embodiments.make("bdx")
    try:
        caps = robot.capabilities()
    finally:
        robot.close()
    quiet = OperatorStyle(reaction_delay=0.02, noise=0.0, dead_zone=0.0)
    person = np.array([2.5, 0.0, 1.7, 1.0, 0.0, 0.0, 0.0])  # 2.5 m ahead: the default operator walks to them
    a, b = (ScriptedOperator("default", caps, np.random.default_rng(0), quiet) for _ in range(2))
    for k in range(100):
        fa = a.act(k * 0.02, person, np.zeros(3), a.mode)
        b.act(k * 0.02, person, np.zeros(3), b.mode)
    assert fa.mode == "walk" and fa.axes[channel_index("walk.vx")] > 0.2
    executed = np.zeros(len(CHANNEL_NAMES))
    b.take_over(executed, "walk", 2.0)
    fb = b.act(2.02, person, np.zeros(3), "walk")
    # b starts from the executed (neutral) sticks and moves a step toward its targets; a goes on where it was
    gain = 1 - np.exp(-0.02 / quiet.smoothing)
    assert fb.axes[channel_index("walk.vx")] == pytest.approx(gain * fa.axes[channel_index("walk.vx")], rel=0.3)
    b.take_over(executed, "stand", 2.02)
    assert b.act(2.04, person, np.zeros(3), "stand").mode == "stand"  # a mode handed over is held at least 1 s
    with pytest.raises(ValueError, match="finite normalized channels"):
        b.take_over(np.full(len(CHANNEL_NAMES), np.nan), "walk", 2.04)


def _caps():
    robot = embodiments.make("bdx")
    try:
        return robot.capabilities()
    finally:
        robot.close()


def test_a_shadow_overruled_by_a_standing_model_is_free_to_walk_in_its_label_windows():
    """The shadow keeps wanting to walk (the person 2.5 m away) while the model keeps the robot standing. A
    label copy must be free to press walk: the shadow's own overruled presses do not restart the 1 s hold
    (the hold counts from the executed mode's last change, here never)."""
    caps = _caps()
    quiet = OperatorStyle(reaction_delay=0.02, noise=0.0, dead_zone=0.0)
    person = np.array([2.5, 0.0, 1.7, 1.0, 0.0, 0.0, 0.0])
    shadow = ScriptedOperator("default", caps, np.random.default_rng(1), quiet)
    walked = 0
    for k in range(500):
        t = k * 0.02
        if k >= 100 and k % 25 == 0:  # a label copy every half second, let loose for N = 25 frames
            copy_ = copy.deepcopy(shadow)
            modes = [copy_.act(t + i * 0.02, person, np.zeros(3), "stand").mode for i in range(25)]
            walked += "walk" in modes
        shadow.act(t, person, np.zeros(3), "stand")
        shadow.take_over(np.zeros(len(CHANNEL_NAMES)), "stand", t)
    # the operator presses walk at 3/s once allowed: within 25 frames in ~78 % of the 16 copies (10-12 over
    # seeds 0-5; the old rule, which restarted the hold at each overruled press, gave 5)
    assert walked >= 9, walked
    # a mode the model changed is held from that change on
    shadow.take_over(np.zeros(len(CHANNEL_NAMES)), "walk", 10.0)
    shadow.take_over(np.zeros(len(CHANNEL_NAMES)), "stand", 10.02)
    assert shadow._mode_since == pytest.approx(10.02)
    assert all(shadow.act(10.04 + i * 0.02, person, np.zeros(3), "stand").mode == "stand" for i in range(40))


def test_label_copies_press_buttons_at_the_operators_rate_unless_the_model_pressed():
    """The shadow's own discarded behavior presses leave no cooldown; a press the model executed does."""
    caps = _caps()
    person = np.array([1.2, 0.0, 1.7, 1.0, 0.0, 0.0, 0.0])  # in the default operator's comfort band: stand

    def presses(executed_press: bool) -> int:
        shadow = ScriptedOperator("default", caps, np.random.default_rng(2), OperatorStyle(behavior_rate=20.0))
        n = 0
        for k in range(300):
            t = k * 0.02
            if k >= 50 and k % 25 == 0:
                copy_ = copy.deepcopy(shadow)
                n += sum(copy_.act(t + i * 0.02, person, np.zeros(3), "stand").behavior is not None
                         for i in range(25))
            shadow.act(t, person, np.zeros(3), "stand")
            fired = "nod" if executed_press and k % 50 == 0 else None
            shadow.take_over(np.zeros(len(CHANNEL_NAMES)), "stand", t, fired)
        return n

    free, after_model_presses = presses(False), presses(True)
    assert free >= 4, free  # 10 copies at 20x the default rates (~44 presses/min): most copies press
    assert after_model_presses == 0  # the model pressed nod every second: the copies are in its cooldown


@pytest.fixture(scope="module")
def round_file(tmp_path_factory):
    out = tmp_path_factory.mktemp("dagger") / "r1.npz"
    cfg = DaggerConfig(CK, CollectConfig({"default": 0.2, "sad": 0.2}, seed=5, episode_seconds=12.0), label_every=10)
    report = collect_round(cfg, out, workers=1)
    return out, report


def test_a_round_on_two_workers_is_the_same_file_as_on_one(tmp_path):
    # job 0 (10 s) finishes after job 1 (5 s) on two workers; the windows keep the plan's order
    cfg = DaggerConfig(CK, CollectConfig({"default": 0.25}, seed=5, episode_seconds=10.0), label_every=25)
    collect_round(cfg, tmp_path / "two.npz", workers=2)
    collect_round(cfg, tmp_path / "one.npz", workers=1)
    two, one = np.load(tmp_path / "two.npz"), np.load(tmp_path / "one.npz")
    for f in WINDOW_FIELDS:
        np.testing.assert_array_equal(two[f], one[f])
    assert [e["job"] for e in json.loads(two["meta"].tobytes().decode())["episodes"]] == [0, 1]


def test_a_round_labels_the_states_the_model_visits(round_file):
    out, report = round_file
    w = load_windows(out, 15, 25)
    # 2 episodes of 600 frames: label starts 15, 25, ... with 25 frames after them
    per_episode = len(range(15, 600 - 25 + 1, 10))
    assert report.episodes == 2 and report.falls == 0 and len(w) == report.windows == 2 * per_episode
    assert set(w.mood.tolist()) == {mood_index("default"), mood_index("sad")}
    # the label starts where the model's commands left the sticks and then goes the operator's way
    first = np.abs(w.future[:, 0] - w.past[:, -1, :10]).mean()
    last = np.abs(w.future[:, -1] - w.past[:, -1, :10]).mean()
    assert first < 0.05 and last > 2 * first
    meta = json.loads(np.load(out)["meta"].tobytes().decode())
    assert meta["config"]["checkpoint"] == CK and set(meta["per_mood"]) == {"default", "sad"}
    with pytest.raises(AutoOpError, match="already exists"):
        collect_round(DaggerConfig(CK, CollectConfig({"default": 0.1}, seed=5, episode_seconds=6.0)), out, workers=1)
    with pytest.raises(AutoOpError, match="held-out set"):
        DaggerConfig(CK, CollectConfig({"default": 0.1}, seed=916_001))


def test_training_adds_the_round_to_its_windows_and_fingerprint(round_file, tmp_path, monkeypatch):
    out, report = round_file
    data = tmp_path / "ds"
    with DatasetWriter(data) as writer:
        for i in range(4):
            writer.add(make_episode(i, n=70, mood="happy", extra={"split": "train"}))
    cfg = config_from_dict({"preset": "tiny", "steps": 2, "batch_size": 8, "eval_every": 2, "checkpoint_every": 2,
                            "log_every": 1, "val_max_windows": 16})
    base = train(data, tmp_path / "a", cfg, progress=False)
    more = train(data, tmp_path / "b", config_from_dict({**cfg.to_dict(), "extra_windows": [str(out)]}),
                 progress=False)
    assert more.train_windows == base.train_windows + report.windows
    saved = json.loads((tmp_path / "b" / "config.json").read_text())
    assert saved["data_fingerprint"].count("+sha256:") == 1
    from autoop.hri import dagger

    reads = []
    real = dagger.load_windows
    monkeypatch.setattr(dagger, "load_windows", lambda *a: reads.append(a[0]) or real(*a))
    thrice = train(data, tmp_path / "w", config_from_dict({**cfg.to_dict(), "extra_windows": [str(out)] * 3}),
                   progress=False)
    assert thrice.train_windows == base.train_windows + 3 * report.windows and reads == [str(out)]  # read once
    weighted = json.loads((tmp_path / "w" / "config.json").read_text())["data_fingerprint"]
    assert weighted.count("+sha256:") == 3 and weighted.startswith(saved["data_fingerprint"])
    # held once, drawn three times: the same run as a file that holds the windows three times over
    held = prepare_data(data, config_from_dict({**cfg.to_dict(), "extra_windows": [str(out)] * 3}),
                        cfg.model_config("ours"), seed=0)
    assert len(held.train) == base.train_windows + report.windows and held.draws_per_epoch == thrice.train_windows
    w = load_windows(out, 15, 25)
    save_windows(tmp_path / "x3.npz", {f: np.concatenate([getattr(w, f)] * 3) for f in WINDOW_FIELDS}, {})
    copies = train(data, tmp_path / "x3", config_from_dict({**cfg.to_dict(),
                                                            "extra_windows": [str(tmp_path / "x3.npz")]}),
                   progress=False)
    assert copies.train_windows == thrice.train_windows
    (a, _), (b, _) = load_checkpoint(tmp_path / "w"), load_checkpoint(tmp_path / "x3")
    for k, v in a.normalizer.to_dict().items():
        assert v == pytest.approx(b.normalizer.to_dict()[k], rel=1e-6), k
    for (name, x), (_, y) in zip(a.state_dict().items(), b.state_dict().items(), strict=True):
        assert torch.allclose(x, y, rtol=1e-4, atol=1e-6), name
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"junk")
    with pytest.raises(AutoOpError, match="not a readable DAgger window file"):
        load_windows(bad, 15, 25)
    assert main(["train", "--data", str(data), "--out", str(tmp_path / "c"), "--extra-windows",
                 str(tmp_path / "none.npz")]) == 2


def test_the_commands_collect_a_round_and_train_on_it(tmp_path, capsys):
    out = tmp_path / "round1.npz"
    assert main(["data", "dagger", "--checkpoint", CK, "--out", str(out), "--minutes", "default=0.1",
                 "--episode-seconds", "6", "--seed", "7", "--label-every", "20", "--workers", "1",
                 "--discrete", "sample", "--mode-hold", "0.5"]) == 0
    assert "label windows from 1 episodes" in capsys.readouterr().out
    assert len(load_windows(out, 15, 25)) == len(range(15, 300 - 25 + 1, 20))
    runtime = json.loads(np.load(out)["meta"].tobytes().decode())["config"]["runtime"]
    assert runtime == {"discrete": "sample", "mode_hold": 0.5}  # the driving model's runtime, as given
    assert main(["data", "dagger", "--checkpoint", CK, "--out", str(tmp_path / "op.npz"), "--as-operator", "op_a"]) == 2
    assert "--as-operator" in capsys.readouterr().err  # the shipped model has no operator table
    data = tmp_path / "ds"
    with DatasetWriter(data) as writer:
        for i in range(3):
            writer.add(make_episode(i, n=70, mood="happy", extra={"split": "train"}))
    assert main(["train", "--data", str(data), "--extra-windows", str(out), "--out", str(tmp_path / "run"),
                 "--config", "tiny", "--steps", "2", "--seed", "0", "--quiet"]) == 0
    assert "+sha256:" in json.loads((tmp_path / "run" / "config.json").read_text())["data_fingerprint"]
    assert main(["data", "dagger", "--checkpoint", CK, "--out", str(out)]) == 2  # never overwritten


def test_a_population_round_is_labelled_by_the_operator_a_collection_would_draw(tmp_path):
    from autoop.data.store import Dataset
    from autoop.hri.collect import collect

    plan = dict(minutes={"default": 0.2, "sad": 0.1}, seed=23, episode_seconds=6.0, test_fraction=0.0,
                operators="multimodal")
    report = collect_round(DaggerConfig(CK, CollectConfig(**plan), label_every=20), tmp_path / "r.npz", workers=1)
    collect(tmp_path / "ds", CollectConfig(**plan), workers=1)
    drawn = {e.meta.extra["job"]: e.meta.operator for e in Dataset.open(tmp_path / "ds")}
    meta = json.loads(np.load(tmp_path / "r.npz")["meta"].tobytes().decode())
    labelled = {s["job"]: s["operator"] for s in meta["episodes"]}
    assert report.episodes == 3 and labelled == drawn and set(drawn.values()) <= {"op_a", "op_b", "op_c"}
    assert meta["config"]["episodes"]["operators"] == "multimodal"
    scripted = {**plan, "minutes": {"sad": 0.1}, "operators": "scripted"}
    collect_round(DaggerConfig(CK, CollectConfig(**scripted), label_every=20), tmp_path / "s.npz", workers=1)
    names = [s["operator"] for s in json.loads(np.load(tmp_path / "s.npz")["meta"].tobytes().decode())["episodes"]]
    assert names == ["scripted-sad"]
