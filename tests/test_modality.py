"""Matched situations, modality statistics and the mode-averaging benchmark (autoop/eval/modality.py,
benchmarks/mode_averaging.py; issue 18)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from autoop.data.episode import Episode, EpisodeMeta, grid_times
from autoop.data.store import DatasetWriter
from autoop.eval.modality import (
    SITUATIONS,
    channel_value,
    matched_situation,
    modality,
    mode_gap,
    share_between,
    situation_windows,
)
from autoop.hri.operator import POLICIES
from autoop.model.checkpoint import save_checkpoint
from interface import MODES, MOODS, CommandBatch, channel_index, quat_from_yaw
from interface.channels import NUM_CHANNELS
from model_factories import make_model
from test_readme import run_benchmark

YAW = channel_index("walk.yaw_rate")


def bimodal(seed: int, n: int = 400) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.where(rng.random(n) < 0.5, -0.8, 0.8) + rng.normal(0, 0.08, n)


def test_a_two_reaction_sample_is_bimodal_and_its_mean_lies_between_the_modes():
    x = bimodal(0)
    m = modality(x)
    assert m.components >= 2 and m.dbic > 0.1 and m.bimodality > 0.555
    assert 0.4 < m.minority_sign <= 0.5
    gap = mode_gap(x)
    assert gap is not None and gap[0] < -0.4 and gap[1] > 0.4
    # the deterministic answer to two reactions, their mean, is between them; the reactions are not
    assert share_between(np.full(50, x.mean()), gap) == 1.0
    assert share_between(bimodal(1), gap) < 0.05


def test_a_one_reaction_sample_is_unimodal_and_has_no_mode_gap():
    x = np.random.default_rng(2).normal(0.6, 0.1, 400)
    m = modality(x)
    assert m.components == 1 and m.dbic == 0.0 and m.minority_sign == 0.0 and m.bimodality < 0.555
    assert mode_gap(x) is None
    assert np.isnan(share_between(x, None))


def test_modality_refuses_non_finite_values_and_describes_tiny_samples():
    with pytest.raises(ValueError, match="1 of 3 values are not finite"):
        modality(np.array([0.1, np.nan, 0.2]))
    small = modality(np.array([0.5, -0.5, 0.4]))
    assert small.n == 3 and np.isnan(small.dbic) and small.components == 1
    assert small.minority_sign == pytest.approx(1 / 3)


def test_matched_situations_follow_the_moods_policies():
    d, sad = POLICIES["default"], POLICIES["sad"]
    assert matched_situation("default", d.distance + 1.0, 0.0) == "ahead-far"
    assert matched_situation("default", d.distance + 0.2, 0.0) is None  # near enough already
    assert matched_situation("default", d.distance + 1.0, 0.5 * (d.distance + 1.0)) is None  # off the front
    assert matched_situation("sad", 0.5 * sad.flee_distance, 0.1) == "close-turn-away"
    assert matched_situation("sad", 0.5 * sad.flee_distance, 0.0) is None  # dead ahead: no side to flee from
    assert matched_situation("sad", -0.5, 0.1) is None  # behind
    assert matched_situation("sad", 3.0, 0.0) is None  # sad has no preferred distance


def test_the_turn_away_channel_is_signed_by_the_bearing():
    axes = np.zeros((2, NUM_CHANNELS))
    axes[:, YAW] = [0.7, 0.7]
    ch = SITUATIONS["close-turn-away"][0]
    np.testing.assert_allclose(channel_value(ch, axes, np.array([0.3, -0.3])), [0.7, -0.7])
    np.testing.assert_allclose(channel_value("walk.yaw_rate", axes, np.array([0.3, -0.3])), [0.7, 0.7])


def test_situation_windows_need_a_tracked_person_and_walking():
    sad, default = MOODS.index("sad"), MOODS.index("default")
    h = np.zeros((4, 8))
    h[:, 7] = 1
    h[:, :2] = [0.9, 0.2]
    h[2, 7] = 0  # not tracked
    mood = np.array([sad, sad, sad, default])
    walking = np.array([True, False, True, True])
    out = situation_windows(h, mood, walking)
    assert out["close-turn-away"].tolist() == [0]  # 1 stands, 2 is untracked, 3 is default at 0.92 m
    assert out["ahead-far"].tolist() == []


def turning_episode(seed: int, yaw: float, n: int = 150) -> Episode:
    """sad, a person standing 0.9 m ahead and 0.2 m to the left of a robot at the origin; the operator
    walks and turns at ``yaw`` throughout."""
    head = np.tile([0.9, 0.2, 1.7, *quat_from_yaw(np.pi)], (n, 1))
    robot = np.tile([0.0, 0.0, 0.3, *quat_from_yaw(0.0)], (n, 1))
    axes = np.zeros((n, NUM_CHANNELS))
    axes[:, YAW] = yaw
    commands = CommandBatch(grid_times(0.0, n), axes, np.full(n, MODES.index("walk"), np.int8),
                            np.zeros(n, np.int16))
    meta = EpisodeMeta(mood="sad", embodiment="bdx", operator=f"op{seed % 2}", participant=f"p{seed}",
                       source="sim", seed=seed, extra={"split": "test"})
    return Episode(meta, head, robot, np.ones(n, bool), commands)


def test_the_benchmark_reads_a_two_reaction_dataset(tmp_path, monkeypatch, capsys):
    with DatasetWriter(tmp_path / "ds", robot_type="bdx") as w:
        for s in range(6):
            w.add(turning_episode(s, 0.8 if s % 2 else -0.8))
    runs = []
    for variant in ("transformer", "ours"):
        run = tmp_path / variant
        save_checkpoint(run, make_model(variant).eval(), extra={"data_fingerprint": "sha256:x", "seed": 0,
                                                                "steps": 0})
        runs += ["--checkpoint", str(run)]
    out = tmp_path / "ma.json"
    code = run_benchmark("benchmarks/mode_averaging.py",
                         ["--data", str(tmp_path / "ds"), *runs, "--samples", "2", "--stride", "10",
                          "--json", str(out), "--figure", str(tmp_path / "ma.png")], monkeypatch)
    assert code == 0, capsys.readouterr().out
    rows = {r["source"]: r for r in json.loads(out.read_text())["rows"]}
    labels = rows["operator labels"]
    assert labels["situation"] == "close-turn-away" and labels["windows"] > 20
    assert labels["components"] >= 2 and labels["between"] == 0.0 and labels["w1"] == 0.0
    assert rows["transformer (prediction)"]["values"] == labels["windows"]
    assert rows["ours (samples)"]["values"] == 2 * labels["windows"]
    assert "ours (mean of 2 samples)" in rows
    assert (tmp_path / "ma.png").stat().st_size > 0
    assert "ahead-far | - | (no window)" in capsys.readouterr().out
