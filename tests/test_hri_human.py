"""The simulated person: seeded, physically plausible, covering every activity, reacting to the robot."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from autoop.hri.human import (
    ACTIVITIES,
    MAX_SPEED,
    PARTICIPANT_RANGES,
    Participant,
    SimulatedHuman,
    head_quat,
    sample_participants,
)
from embodiments.scene import CaptureVolume
from interface import (
    check_poses,
    quat_from_axis_angle,
    quat_from_yaw,
    quat_mul,
    quat_rotate,
    wrap_angle,
    yaw_of,
)

DT = 0.02
ROBOT_AT_ORIGIN = np.array([0.0, 0.0, 0.6, 1.0, 0.0, 0.0, 0.0])
VOLUME = CaptureVolume()


def simulate(participant: Participant, seconds: float, seed: int, robot=ROBOT_AT_ORIGIN, dt: float = DT):
    """Head poses (n+1, 7), activities (n+1,), ground velocities (n+1, 2), reset pose first."""
    human = SimulatedHuman(participant, VOLUME, np.random.default_rng(seed))
    poses, acts, vels = [human.reset()], [human.activity], [human.velocity]
    for _ in range(round(seconds / dt)):
        poses.append(human.step(dt, robot))
        acts.append(human.activity)
        vels.append(human.velocity)
    return np.array(poses), np.array(acts), np.array(vels)


def pitch_of(q: np.ndarray) -> np.ndarray:
    """Pitch (rad, + down) of yaw-then-pitch quaternions."""
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.arcsin(np.clip(2.0 * (w * y - z * x), -1.0, 1.0))


@pytest.fixture(scope="module")
def base() -> Participant:
    return sample_participants(4, 7)[1]


@pytest.fixture(scope="module")
def long_run(base):
    """Five minutes with a stationary robot at the origin."""
    return simulate(base, 300.0, seed=11)


# ---------------------------------------------------------------------------------------------- participants


def test_sample_participants_deterministic_distinct_and_in_range():
    a, b = sample_participants(8, 3), sample_participants(8, 3)
    assert a == b
    assert a != sample_participants(8, 4)
    assert [p.id for p in a] == [f"p{i:02d}" for i in range(8)]
    for name, (lo, hi) in PARTICIPANT_RANGES.items():
        vals = np.array([getattr(p, name) for p in a])
        assert ((vals >= lo) & (vals <= hi)).all(), name
        assert len(set(vals.tolist())) == len(vals), f"{name} values repeat"
        assert vals.max() - vals.min() > 0.5 * (hi - lo), f"{name} does not span its range"
    assert sample_participants(0, 1) == []
    with pytest.raises(ValueError):
        sample_participants(-1, 0)


def test_participant_rejects_impossible_styles(base):
    for bad in ({"speed": 1.8}, {"speed": 0.1}, {"curiosity": 1.5}, {"accel": 0.0}, {"head_height": float("nan")}):
        with pytest.raises(ValueError):
            dataclasses.replace(base, **bad)


# ---------------------------------------------------------------------------------------------- head pose


def test_head_quat_is_yaw_then_pitch_down_and_canonical():
    rng = np.random.default_rng(0)
    for yaw, pitch in zip(rng.uniform(-4, 4, 50), rng.uniform(-0.8, 0.8, 50)):
        q = np.array(head_quat(yaw, pitch))
        ref = quat_mul(quat_from_yaw(yaw), quat_from_axis_angle(np.array([0.0, 1.0, 0.0]), pitch))
        ref *= np.sign(ref[0]) or 1.0
        np.testing.assert_allclose(q, ref, atol=1e-12)
        assert q[0] >= 0 and abs(np.linalg.norm(q) - 1) < 1e-12
        assert yaw_of(q) == pytest.approx(float(wrap_angle(yaw)), abs=1e-9)
    look = quat_rotate(np.array(head_quat(0.3, 0.4)), np.array([1.0, 0.0, 0.0]))
    assert look[2] == pytest.approx(-np.sin(0.4))  # positive pitch looks down


def test_reset_places_the_person(base):
    human = SimulatedHuman(base, VOLUME, np.random.default_rng(0))
    for _ in range(20):
        pose = human.reset()
        assert pose.shape == (7,)
        assert VOLUME.contains(pose[:2]) and np.hypot(*pose[:2]) >= 1.5
        assert human.activity in ACTIVITIES and np.all(human.velocity == 0)
    pose = human.reset(position=np.array([1.0, -2.0, 0.0]), heading=2.0)
    np.testing.assert_allclose(pose[:3], [1.0, -2.0, base.head_height])
    assert yaw_of(pose[3:]) == pytest.approx(2.0, abs=1e-9)
    with pytest.raises(ValueError):
        human.reset(position=np.array([np.nan, 0.0]))


def test_step_checks_inputs_and_splits_long_steps(base):
    human = SimulatedHuman(base, VOLUME, np.random.default_rng(1))
    with pytest.raises(ValueError):
        human.step(0.0, ROBOT_AT_ORIGIN)
    with pytest.raises(ValueError):
        human.step(DT, np.full(7, np.nan))
    p0 = human.reset(position=np.array([2.0, 2.0]))
    for _ in range(20):
        p1 = human.step(0.5, ROBOT_AT_ORIGIN)  # substepped: still bounded motion
        assert np.isfinite(p1).all()
        assert np.hypot(*(p1[:2] - p0[:2])) <= MAX_SPEED * 0.5 + 1e-9
        p0 = p1


def test_deterministic_in_seed(base):
    a = simulate(base, 20.0, seed=5)
    b = simulate(base, 20.0, seed=5)
    c = simulate(base, 20.0, seed=6)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])


# ---------------------------------------------------------------------------------------------- long run


def test_poses_are_finite_unit_canonical_and_at_head_height(long_run, base):
    poses, _, vel = long_run
    assert np.isfinite(poses).all() and np.isfinite(vel).all()
    np.testing.assert_allclose(np.linalg.norm(poses[:, 3:], axis=1), 1.0, atol=1e-9)
    assert (poses[:, 3] >= 0).all()
    np.testing.assert_allclose(check_poses(poses), poses, atol=1e-9)
    dz = poses[:, 2] - base.head_height
    assert np.abs(dz).max() <= 0.05
    speed = np.hypot(*vel.T)
    assert dz[speed > 0.5].std() > 0.005 and np.abs(dz).max() <= 0.025  # a small bob while walking
    assert np.abs(dz[speed < 0.01]).max() < 0.005


def test_motion_is_speed_and_acceleration_limited(long_run, base):
    poses, _, vel = long_run
    speed = np.hypot(*vel.T)
    assert speed.max() <= MAX_SPEED + 1e-9
    assert 0.4 * base.speed < speed[speed > 0.3].mean() < 1.2 * base.speed
    # The reported velocity is the one that moved the person.
    np.testing.assert_allclose(np.diff(poses[:, :2], axis=0) / DT, vel[1:], atol=1e-9)
    acc = np.hypot(*(np.diff(vel, axis=0) / DT).T)
    assert acc.max() < 4.0 and np.percentile(acc, 99) < 2.5
    head_yaw_rate = np.abs(wrap_angle(np.diff(yaw_of(poses[:, 3:])))) / DT
    assert head_yaw_rate.max() < base.turn_rate + 4.0  # body turn plus a smoothed head turn


def test_every_activity_occurs(long_run):
    _, acts, _ = long_run
    assert set(acts) == set(ACTIVITIES)
    switches = np.count_nonzero(acts[1:] != acts[:-1])
    assert 15 < switches < 150


def test_leaves_the_volume_and_comes_back(long_run):
    poses, acts, _ = long_run
    outside = np.array([not VOLUME.contains(xy) for xy in poses[:, :2]])
    assert 0.01 < outside.mean() < 0.3
    assert set(acts[outside]) <= {"leave"}
    first_out = np.argmax(outside)
    assert not outside[first_out:].all()  # came back in
    beyond = np.max(np.abs(poses[:, :2]) - 0.5 * np.array(VOLUME.size), axis=1)
    assert 0.5 <= beyond.max() <= 1.5 + 0.05


def test_keeps_a_reasonable_distance_from_the_robot(long_run, base):
    poses, acts, _ = long_run
    d = np.hypot(*poses[:, :2].T)
    assert 1.0 < d.mean() < 4.0
    too_close = (d < 0.5 * base.personal_space) & (acts != "approach")
    assert too_close.mean() < 0.01
    approach_end = np.flatnonzero((acts[:-1] == "approach") & (acts[1:] != "approach"))
    assert len(approach_end) > 0
    np.testing.assert_array_less(np.abs(d[approach_end] - base.personal_space), 0.4)


def test_head_follows_the_walk_and_glances_at_the_robot(long_run, base):
    poses, acts, vel = long_run
    speed = np.hypot(*vel.T)
    yaw = yaw_of(poses[:, 3:])
    fast = speed > 0.6
    assert fast.sum() > 1000
    assert np.median(np.abs(wrap_angle(yaw - np.arctan2(vel[:, 1], vel[:, 0])))[fast]) < 0.5
    to_robot = np.abs(wrap_angle(np.arctan2(-poses[:, 1], -poses[:, 0]) - yaw))
    standing = (acts == "stand") & (speed < 0.05)
    assert (to_robot[standing] < 0.4).mean() > 0.5  # standing people watch the robot
    d = np.hypot(*poses[:, :2].T)
    pitch = pitch_of(poses[:, 3:])
    assert (pitch > -0.2).all() and (pitch < 0.7).all()
    assert pitch[(to_robot < 0.3) & (d < 1.8)].mean() > pitch[(to_robot > 1.0) & (d > 2.5)].mean() + 0.1


# ---------------------------------------------------------------------------------------------- styles


def test_glance_rate_sets_how_often_a_walker_looks_away_from_the_path(base):
    def glancing_share(rate: float) -> float:
        style = dataclasses.replace(base, glance_rate=rate, restlessness=1.0, curiosity=0.0)
        poses, acts, vel = simulate(style, 120.0, seed=3)
        walking = (np.hypot(*vel.T) > 0.5) & (acts != "approach")
        off_path = np.abs(wrap_angle(yaw_of(poses[:, 3:]) - np.arctan2(vel[:, 1], vel[:, 0]))) > 0.4
        return float(off_path[walking].mean())

    assert glancing_share(0.5) > glancing_share(0.1) + 0.1


def test_curious_people_approach_and_circle_more(base):
    def share(curiosity: float) -> float:
        style = dataclasses.replace(base, curiosity=curiosity)
        return float(np.mean([np.isin(simulate(style, 120.0, seed=s)[1], ["approach", "circle"]).mean()
                              for s in (2, 3)]))

    assert share(0.9) > share(0.1) + 0.15


def test_participants_move_differently():
    slow, fast = sample_participants(2, 0)
    slow, fast = (slow, fast) if slow.speed < fast.speed else (fast, slow)
    slow, fast = dataclasses.replace(slow, speed=0.6), dataclasses.replace(fast, speed=1.3)
    v_slow = np.hypot(*simulate(slow, 60.0, seed=1)[2].T)
    v_fast = np.hypot(*simulate(fast, 60.0, seed=1)[2].T)
    assert np.percentile(v_fast, 95) > np.percentile(v_slow, 95) + 0.3


def test_steps_away_from_a_robot_that_comes_at_them():
    people = sample_participants(3, 7)
    people[0] = dataclasses.replace(people[0], speed=MAX_SPEED)  # the fastest walker, stepping away too
    for k, p in enumerate(people):
        human = SimulatedHuman(p, VOLUME, np.random.default_rng(k))
        head = human.reset()
        robot = ROBOT_AT_ORIGIN.copy()
        d = []
        for _ in range(2000):  # 40 s of a robot walking at the person at 0.5 m/s
            gap = head[:2] - robot[:2]
            if np.hypot(*gap) > 0.3:
                robot[:2] += 0.5 * DT * gap / np.hypot(*gap)
            head = human.step(DT, robot)
            d.append(np.hypot(*(head[:2] - robot[:2])))
            assert np.hypot(*human.velocity) <= MAX_SPEED + 1e-9
        d = np.array(d)
        assert (d < 0.5 * p.personal_space).mean() < 0.05
        assert d.mean() > 0.7 * p.personal_space
