"""Evaluation metrics on hand-made trajectories, and closed-loop rollouts with replayed human motion."""

from __future__ import annotations

import numpy as np
import pytest

import embodiments
from autoop.data.episode import Episode, EpisodeMeta, grid_times
from autoop.eval import facing_angle_error, mean_squared_derivative, rollout, tracking_error
from interface import (
    NEUTRAL,
    CommandBatch,
    CommandFrame,
    ValidationError,
    channel_index,
    quat_from_yaw,
    to_heading_frame,
)
from interface.timing import DT


def _poses(xy, yaw=0.0, z=0.0):
    xy = np.asarray(xy, dtype=float)
    yaw = np.broadcast_to(yaw, (len(xy),))
    return np.column_stack([xy, np.full(len(xy), z), np.stack([quat_from_yaw(a) for a in yaw])])


def test_facing_angle_error_by_hand():
    robot = _poses([[0, 0]] * 4, yaw=0.0)
    human = _poses([[1, 0], [0, 2], [-3, 0], [1, -1]], z=1.7)
    # 0, 90, 180 and 45 degrees off the robot's forward axis
    assert facing_angle_error(robot, human) == pytest.approx((0 + 90 + 180 + 45) / 4)
    turned = _poses([[0, 0]] * 4, yaw=np.pi / 2)  # facing +y: the same humans are 90, 0, 90, 135 off
    assert facing_angle_error(turned, human) == pytest.approx((90 + 0 + 90 + 135) / 4)


def test_tracking_error_by_hand_is_planar():
    robot = _poses([[0, 0], [1, 1]])
    human = _poses([[3, 4], [1, 2]], z=1.8)  # 5 m and 1 m; the head height does not count
    assert tracking_error(robot, human) == pytest.approx(3.0)


def test_mean_squared_derivative_by_hand():
    t = np.arange(51) * DT
    axes = np.zeros((51, 10))
    axes[:, 0] = t  # 1 per second on one channel of ten
    assert mean_squared_derivative(axes) == pytest.approx(0.1)
    jump = np.zeros((3, 10))
    jump[1:, 3] = 0.1  # one jump of 0.1 in one frame: (0.1 / 0.02)^2 = 25, over 2 diffs x 10 channels
    assert mean_squared_derivative(jump) == pytest.approx(25 / 20)
    assert mean_squared_derivative(np.zeros((1, 10))) == 0.0


def test_metrics_refuse_bad_input():
    with pytest.raises(ValidationError, match="robot_poses"):
        facing_angle_error(np.zeros((3, 6)), np.zeros((3, 7)))
    bad = _poses([[0, 0], [1, 1]])
    bad[1, 0] = np.nan
    with pytest.raises(ValidationError, match="finite"):
        tracking_error(bad, _poses([[0, 0], [1, 1]]))
    with pytest.raises(ValidationError, match="human_poses"):
        tracking_error(_poses([[0, 0]]), _poses([[0, 0], [1, 1]]))
    with pytest.raises(ValidationError, match="axes"):
        mean_squared_derivative(np.zeros((5, 9)))


def _walk_past_episode(seconds=10.0):
    """A person walking a straight line past the robot's start, 1.5 m to its left, at 0.4 m/s."""
    n = int(seconds / DT)
    t = np.arange(n) * DT
    human = _poses(np.column_stack([-2.0 + 0.4 * t, np.full(n, 1.5)]), yaw=0.0, z=1.7)
    robot = _poses([[0.0, 0.0]] * n)
    axes = np.tile(NEUTRAL, (n, 1))
    commands = CommandBatch(grid_times(0.0, n), axes, np.ones(n, dtype=np.int8), np.zeros(n, dtype=np.int16))
    return Episode(EpisodeMeta("default", embodiment="bdx", source="test"), human, robot, np.ones(n, bool), commands)


class _Still:
    name = "still"

    def reset(self, mood, robot, seed):
        pass

    def act(self, t, robot_pose, human_pose, obs):
        return CommandFrame(t, NEUTRAL, "stand")


class _Follower:
    """Turns toward the person and walks when farther than 1.2 m (a hand-written follower)."""

    name = "follower"

    def reset(self, mood, robot, seed):
        pass

    def act(self, t, robot_pose, human_pose, obs):
        axes = NEUTRAL.copy()
        if human_pose is not None:
            local = to_heading_frame(human_pose, robot_pose)
            bearing = np.arctan2(local[1], local[0])
            axes[channel_index("walk.yaw_rate")] = np.clip(2.0 * bearing, -1, 1)
            if np.hypot(local[0], local[1]) > 1.2 and abs(bearing) < 0.6:
                axes[channel_index("walk.vx")] = 0.6
        return CommandFrame(t, axes, "walk")


@pytest.fixture(scope="module")
def bdx():
    robot = embodiments.make("bdx")
    yield robot
    robot.close()


def test_a_follower_scores_better_than_standing_still(bdx):
    ep = _walk_past_episode()
    still = rollout(bdx, ep, _Still(), seed=0)
    follow = rollout(bdx, ep, _Follower(), seed=0)
    a, b = still.metrics(), follow.metrics()
    assert not still.fell and not follow.fell
    assert b["fae_deg"] < a["fae_deg"] - 20 and b["te_m"] < a["te_m"]
    assert a["msd"] == 0.0 and b["walk_fraction"] == 1.0
    # the metrics are those of the recorded poses of the rollout
    assert a["fae_deg"] == pytest.approx(facing_angle_error(still.robot_poses, still.human_poses))
    assert len(still.axes) == len(ep) and np.array_equal(still.human_poses, ep.human_pose.astype(float))


def test_rollouts_are_reproducible_and_can_be_cut_short(bdx):
    ep = _walk_past_episode(4.0)
    r1 = rollout(bdx, ep, _Follower(), seed=3, seconds=2.0)
    r2 = rollout(bdx, ep, _Follower(), seed=3, seconds=2.0)
    assert len(r1.axes) == 100 and np.array_equal(r1.robot_poses, r2.robot_poses)


class _SeedRecorder(_Still):
    def __init__(self):
        self.seeds = []

    def reset(self, mood, robot, seed):
        self.seeds.append(seed)


def test_each_episode_gets_its_own_policy_seed_and_every_policy_the_same(bdx):
    # one evaluation seed used to seed every episode's policy alike: a model's sampled read-out then drew its
    # behaviors at the same points of one stream in every episode (autoop.eval.rollout.episode_seed)
    a = _walk_past_episode(1.0)
    human = a.human_pose.copy()
    human[:, 1] += 0.5  # another person's motion
    b = Episode(a.meta, human, a.robot_pose, a.human_tracked, a.commands)
    first, second = _SeedRecorder(), _SeedRecorder()
    for policy in (first, second):
        for ep in (a, b, a):
            rollout(bdx, ep, policy, seed=0, seconds=0.1)
        rollout(bdx, a, policy, seed=1, seconds=0.1)
    assert first.seeds == second.seeds  # paired: the same seed for every policy on an episode
    sa, sb, sa2, sa1 = first.seeds
    assert sa == sa2 and len({sa, sb, sa1}) == 3
