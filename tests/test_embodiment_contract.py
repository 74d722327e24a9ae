"""The adapter contract, run against every registered embodiment (short MuJoCo rollouts only)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import embodiments
from embodiments.capabilities import Capabilities, unsupported
from embodiments.contract import Embodiment
from embodiments.contract_thresholds import THRESHOLDS as T
from interface import UnknownNameError, ValidationError, quat_from_yaw, yaw_of
from interface.timing import CONTROL_HZ

NAMES = embodiments.names()


class StandOnly(embodiments.Bdx):
    """A stand-only adapter (not registered): bdx declaring every walk channel unsupported. Such adapters
    are legitimate (a robot on a fixed base, a torso on a stand); the contract must let them pass."""

    name = "stand-only"

    def capabilities(self) -> Capabilities:
        caps = super().capabilities()
        channels = tuple(unsupported(c.channel, "stand-only adapter") if c.channel.startswith("walk.") else c
                         for c in caps.channels)
        return dataclasses.replace(caps, name=self.name, channels=channels)


def make(name: str, **kw) -> Embodiment:
    """An embodiment, or a skip that says why it cannot be built here (a plug-in without its assets)."""
    if name == StandOnly.name:
        return StandOnly(**kw)
    try:
        return embodiments.make(name, **kw)
    except embodiments.EmbodimentUnavailable as e:
        pytest.skip(f"{name}: {e}")


@pytest.fixture(scope="module", params=NAMES + [StandOnly.name])
def robot(request) -> Embodiment:
    r = make(request.param)
    yield r
    r.close()


def drive(robot: Embodiment, axes: dict, mode: str, seconds: float, behavior: str | None = None):
    obs = None
    for k in range(int(round(seconds * CONTROL_HZ))):
        robot.apply({"axes": axes, "mode": mode, "behavior": behavior if k == 0 else None})
        obs = robot.step()
    return obs


def heading_displacement(start, end) -> np.ndarray:
    yaw = float(yaw_of(start[3:]))
    d = end[:2] - start[:2]
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])


def test_registry_lists_and_rejects_unknown():
    assert "bdx" in NAMES
    with pytest.raises(UnknownNameError, match=r"unknown embodiment 'bdxx'.*did you mean 'bdx'"):
        embodiments.get("bdxx")


def test_capabilities_cover_every_channel_and_behavior(robot):
    caps = robot.capabilities()
    assert len(caps.channels) == 10
    for c in caps.channels:
        if c.supported:
            assert c.unit and c.drives
        else:
            assert c.note, f"{c.channel} unsupported without a reason"
    assert caps.to_dict()["name"] == robot.name


@pytest.mark.parametrize("channel,sign,index", [
    ("walk.vx", 1.0, 0), ("walk.vx", -1.0, 0), ("walk.vy", 1.0, 1), ("walk.vy", -1.0, 1),
])
def test_walk_command_signs(robot, channel, sign, index):
    start = robot.reset(1).root_pose
    drive(robot, {}, "stand", 0.5)
    end = drive(robot, {channel: T.command_fraction * sign}, "walk", T.seconds)
    assert not end.fallen
    disp = heading_displacement(start, end.root_pose)
    if not robot.capabilities().channel(channel).supported:  # an unsupported channel moves nothing
        assert np.linalg.norm(disp) < T.unsupported_drift, f"{channel} is unsupported but the robot moved {disp}"
        return
    declared = abs(robot.capabilities().channel(channel).to_physical(T.command_fraction * sign)) * T.seconds
    assert sign * disp[index] > T.min_progress * declared, f"{channel}={sign}: moved {disp}, declared {declared:.2f} m"
    assert abs(disp[1 - index]) < abs(disp[index])


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_turn_sign(robot, sign):
    start = robot.reset(2).root_pose
    end = drive(robot, {"walk.yaw_rate": T.command_fraction * sign}, "walk", T.seconds)
    turned = (float(yaw_of(end.root_pose[3:])) - float(yaw_of(start[3:])) + np.pi) % (2 * np.pi) - np.pi
    if not robot.capabilities().channel("walk.yaw_rate").supported:  # an unsupported channel turns nothing
        assert abs(turned) < T.unsupported_turn and not end.fallen, f"turned {turned:.2f} rad"
        return
    declared = abs(robot.capabilities().channel("walk.yaw_rate").to_physical(T.command_fraction)) * T.seconds
    assert sign * turned > T.min_progress * declared and not end.fallen, f"turned {turned:.2f}, declared {declared:.2f}"


@pytest.mark.parametrize("channel,which", [("head.yaw", 0), ("head.pitch", 1)])
def test_head_signs_in_stand(robot, channel, which):
    caps = robot.capabilities()
    if not caps.channel(channel).supported:
        pytest.skip(f"{robot.name} does not support {channel}")
    robot.reset(3)
    for sign in (1.0, -1.0):
        drive(robot, {channel: 0.7 * sign}, "stand", 1.0)
        measured = robot.controller.head_angles(robot.data)[which]
        expected = caps.channel(channel).to_physical(0.7 * sign)
        assert sign * measured > 0
        assert abs(measured - expected) < T.head_tolerance


def test_no_nan_through_a_random_sequence(robot):
    rng = np.random.default_rng(0)
    robot.reset(4)
    for k in range(150):
        if k % 25 == 0:
            axes = {"walk.vx": rng.uniform(-1, 1), "walk.yaw_rate": rng.uniform(-1, 1),
                    "head.yaw": rng.uniform(-1, 1), "head.pitch": rng.uniform(-1, 1)}
            mode = "walk" if rng.random() < 0.7 else "stand"
        robot.apply({"axes": axes, "mode": mode})
        obs = robot.step()
        for arr in (obs.root_pose, obs.head_pose, obs.joint_pos, obs.joint_vel, obs.velocity):
            assert np.isfinite(arr).all()
    m = robot.metrics()
    assert m.steps == 150 and np.isfinite(m.realtime_factor) and m.realtime_factor > 0


def test_clamping_is_reported(robot):
    robot.reset(5)
    applied = robot.apply({"axes": {"walk.vx": 1.5, "gait.energy": -0.2}, "mode": "walk"})
    assert applied.clamp.total == 2
    assert applied.clamp.per_channel == {"walk.vx": 1, "gait.energy": 1}
    robot.step()
    assert robot.metrics().clamped == 2
    # what goes to the robot is in range and slew-limited from rest (4/s: 0.08 a tick)
    nxt = robot.apply({"axes": {"walk.vx": 1.5}, "mode": "walk"})
    assert nxt.frame.axis("walk.vx") == pytest.approx(0.08)
    assert robot.metrics().clamped == 3


def test_bad_commands_are_refused_with_clear_errors(robot):
    robot.reset(6)
    with pytest.raises(UnknownNameError, match="unknown behavior 'moonwalk'"):
        robot.apply({"axes": {}, "mode": "stand", "behavior": "moonwalk"})
    with pytest.raises(UnknownNameError, match=r"unknown channel 'walk.vz'"):
        robot.apply({"axes": {"walk.vz": 0.1}, "mode": "walk"})
    with pytest.raises(ValidationError, match=r"axes\[walk.vx\]=nan"):
        robot.apply({"axes": {"walk.vx": float("nan")}, "mode": "walk"})
    with pytest.raises(ValidationError, match="may only start in mode"):
        robot.apply({"axes": {}, "mode": "walk", "behavior": "dance"})
    with pytest.raises(ValidationError, match="shape"):
        robot.apply(np.zeros(7))
    with pytest.raises(ValidationError, match="unknown keys"):
        robot.apply({"axes": {}, "mood": "happy"})


def test_same_seed_same_rollout(robot):
    """Determinism on every robot: a second instance, the same seed and commands, the same state."""
    other = make(robot.name)
    for r in (robot, other):
        r.reset(7)
        drive(r, {"walk.vx": 0.6, "walk.yaw_rate": 0.3, "head.yaw": 0.4}, "walk", 1.5)
    np.testing.assert_array_equal(robot.data.qpos, other.data.qpos)
    np.testing.assert_array_equal(robot.data.qvel, other.data.qvel)
    other.close()


def walks(robot: Embodiment) -> bool:
    return any(robot.capabilities().channel(c).supported for c in ("walk.vx", "walk.vy", "walk.yaw_rate"))


def test_deadman_brings_the_robot_to_a_stand(robot):
    robot.reset(8)
    drive(robot, {"walk.vx": 0.8}, "walk", 1.5)
    if walks(robot):
        assert robot.observe().mode == "walk"
    statuses, positions = [], []
    for _ in range(int(T.deadman_seconds * CONTROL_HZ)):  # commands stop arriving: step() without apply()
        obs = robot.step()
        statuses.append(robot._last_applied.safety.deadman)
        positions.append(obs.root_pose[:2])
    assert statuses[-1] and robot._last_applied.frame.mode == "stand"
    assert obs.mode == "stand" and not obs.fallen
    drift = np.linalg.norm(positions[-1] - positions[-CONTROL_HZ])  # over the last second
    assert drift < T.deadman_drift, f"still moving {drift:.3f} m/s after the dead man engaged"
    assert robot.metrics().deadman_steps > 0


def test_behaviors_play_and_report(robot):
    caps = robot.capabilities()
    if "nod" not in caps.behaviors:
        pytest.skip("no nod")
    robot.reset(9)
    drive(robot, {}, "stand", 0.3)
    applied = robot.apply({"axes": {}, "mode": "stand", "behavior": "nod"})
    assert applied.behavior_started == "nod"
    robot.step()
    assert robot.observe().behavior == "nod"
    second = robot.apply({"axes": {}, "mode": "stand", "behavior": "nod"})
    assert second.behavior_rejected is not None and "still playing" in second.behavior_rejected[1]
    obs = drive(robot, {}, "stand", 1.2)
    assert obs.behavior is None and not obs.fallen


def test_capture_volume_tracks_the_person(robot):
    inside = np.concatenate([[1.0, 0.5, 1.7], quat_from_yaw(np.pi)])
    outside = np.concatenate([[3.5, 0.0, 1.7], quat_from_yaw(np.pi)])
    obs = robot.reset(10, human_pose=inside)
    assert obs.human_tracked
    np.testing.assert_allclose(obs.human_pose, inside)
    robot.set_human(outside)
    obs = robot.step()
    assert not obs.human_tracked
    np.testing.assert_allclose(obs.human_pose, inside)  # the last tracked pose
    robot.set_human(np.full(7, np.nan))  # a lost mocap frame
    assert not robot.step().human_tracked
    with pytest.raises(ValidationError, match="human_pose"):
        robot.set_human(np.zeros(3))


def test_reset_pose_and_observation_frames(robot):
    pose = np.concatenate([[1.0, -2.0, 0.0], quat_from_yaw(0.7)])
    obs = robot.reset(11, root_pose=pose)
    np.testing.assert_allclose(obs.root_pose[:2], [1.0, -2.0], atol=0.05)
    assert abs(float(yaw_of(obs.root_pose[3:])) - 0.7) < 0.02
    assert obs.t == 0.0 and obs.mode == "stand"
    assert len(obs.joint_names) == len(obs.joint_pos) == len(obs.joint_vel)


def test_assist_is_off_by_default_and_measured_when_on(robot):
    off = robot
    off.reset(12)
    drive(off, {"walk.vx": 0.6}, "walk", 1.0)
    assert off.metrics().assist_peak == 0.0
    on = make(robot.name, assist=True)
    on.reset(12)
    drive(on, {"walk.vx": 0.6}, "walk", 1.0)
    m = on.metrics()
    on.close()
    assert 0.0 < m.assist_mean <= m.assist_peak < 1.0  # a fraction of body weight, recorded every step
