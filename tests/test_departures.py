"""Situation bins of a closed loop (autoop/eval/departures.py): the FAE splits exactly over them."""

from __future__ import annotations

import numpy as np
import pytest

import embodiments
from autoop.eval.departures import bin_labels, fae_gap_by_bin, profile, situations
from autoop.eval.metrics import facing_angle_error
from autoop.eval.rollout import ScriptedPolicy, rollout
from factories import make_episode
from interface import NUM_CHANNELS, ValidationError, channel_index, quat_from_yaw


def poses(xy: np.ndarray, yaw: np.ndarray, z: float = 0.0) -> np.ndarray:
    return np.array([[x, y, z, *quat_from_yaw(float(a))] for (x, y), a in zip(xy, yaw)])


def test_a_person_on_the_left_behind_the_side_is_one_bin_turned_toward_by_a_left_turn():
    t = 10
    robot = poses(np.zeros((t, 2)), np.zeros(t))
    human = poses(np.tile([2.0 * np.cos(np.radians(120)), 2.0 * np.sin(np.radians(120))], (t, 1)), np.zeros(t), 1.6)
    s = situations(robot, human)
    assert np.allclose(s.distance_m, 2.0) and np.allclose(s.bearing_deg, 120.0)
    assert bin_labels()[s.bin[0]] == "1.2-2.5 m, 90-150 deg" and len(set(s.bin)) == 1
    axes = np.zeros((t, NUM_CHANNELS))
    axes[:, channel_index("walk.yaw_rate")] = 0.5  # counter-clockwise: toward a person on the left
    p = profile([(robot, human, axes, ["walk"] * 4 + ["stand"] * 6)])
    k = s.bin[0]
    assert p.share[k] == 1.0 and p.bearing_deg[k] == pytest.approx(120.0) and p.fae_deg == pytest.approx(120.0)
    assert p.walk[k] == pytest.approx(0.4) and p.toward[k] == pytest.approx(0.5)
    assert np.isnan(p.toward[0])  # an empty bin has no mean
    mirrored = poses(np.tile([human[0, 0], -human[0, 1]], (t, 1)), np.zeros(t), 1.6)
    assert profile([(robot, mirrored, axes, ["walk"] * t)]).toward[k] == pytest.approx(-0.5)  # away


def test_the_gap_terms_sum_to_the_difference_of_the_two_facing_angle_errors():
    rng = np.random.default_rng(3)

    def run(t):
        robot = poses(rng.normal(size=(t, 2)), rng.uniform(-np.pi, np.pi, t))
        human = poses(rng.normal(scale=2.0, size=(t, 2)), np.zeros(t), 1.6)
        return robot, human, rng.uniform(-1, 1, (t, NUM_CHANNELS)), list(rng.choice(["walk", "stand"], t))

    a_runs, b_runs = [run(300), run(300)], [run(300), run(300)]
    a, b = profile(a_runs), profile(b_runs)
    assert a.fae_deg == pytest.approx(np.mean([facing_angle_error(r, h) for r, h, *_ in a_runs]))
    assert np.nansum(a.share) == pytest.approx(1.0)
    assert fae_gap_by_bin(a, b).sum() == pytest.approx(a.fae_deg - b.fae_deg)


def test_a_real_rollouts_profile_has_the_benchmarks_fae():
    robot = embodiments.make("bdx")
    try:
        r = rollout(robot, make_episode(4, n=150, mood="default"), ScriptedPolicy(), 0)
    finally:
        robot.close()
    p = profile([(r.robot_poses, r.human_poses, r.axes, r.modes)])
    assert p.frames == len(r.axes) and p.fae_deg == pytest.approx(r.metrics()["fae_deg"])


def test_bad_runs_say_which_and_what():
    t = 5
    robot = poses(np.zeros((t, 2)), np.zeros(t))
    with pytest.raises(ValidationError, match=r"runs\[0\]"):
        profile([(robot, robot, np.zeros((t, 3)), ["walk"] * t)])
    with pytest.raises(ValidationError, match="poses"):
        situations(robot, robot[:3])
    with pytest.raises(ValidationError, match="runs"):
        profile([])
