"""The scripted operator, in closed loop with the biped in MuJoCo, against a person standing still."""

from __future__ import annotations

import numpy as np
import pytest

import embodiments
from autoop.hri.operator import POLICIES, ScriptedOperator
from interface import BEHAVIOR_NAMES, CommandBatch, behavior, quat_from_yaw, to_heading_frame
from interface.timing import DT


@pytest.fixture(scope="module")
def robot():
    r = embodiments.make("bdx")
    yield r
    r.close()


def run(robot, mood: str, human_xy, seconds: float, seed: int = 0):
    rng = np.random.default_rng(seed)
    obs = robot.reset(seed)
    head = np.concatenate([[*human_xy, 1.7], quat_from_yaw(np.pi)])
    robot.set_human(head)
    op = ScriptedOperator(mood, robot.capabilities(), rng)
    frames, dist = [], []
    for k in range(int(seconds / DT)):
        frame = op.act(k * DT, to_heading_frame(head, obs.root_pose), obs.velocity, obs.mode)
        frames.append(frame)
        robot.apply(frame)
        obs = robot.step()
        dist.append(float(np.hypot(*(head[:2] - obs.root_pose[:2]))))
        assert not obs.fallen
    return CommandBatch.from_frames(frames), np.array(dist), obs


def test_default_closes_distance_to_a_far_person(robot):
    _, dist, _ = run(robot, "default", (3.0, 0.8), 14.0)
    assert dist[0] > 3.0 and dist[-1] < 2.0


def test_default_faces_the_person(robot):
    _, _, obs = run(robot, "default", (0.0, 2.5), 12.0)  # person to the left
    local = to_heading_frame(np.concatenate([[0.0, 2.5, 1.7], quat_from_yaw(0.0)]), obs.root_pose)
    assert abs(np.arctan2(local[1], local[0])) < 0.6


@pytest.mark.parametrize("mood", ["angry", "sad"])
def test_angry_and_sad_walk_away_when_approached(robot, mood):
    _, dist, _ = run(robot, mood, (0.9, 0.0), 14.0)
    assert dist[-1] > dist[0] + 0.5


def test_sad_looks_down_and_shy_looks_away(robot):
    sad, _, _ = run(robot, "sad", (4.0, 0.0), 8.0)
    assert np.mean(sad.axes[:, 3]) > 0.3  # head.pitch: + looks down
    shy, _, _ = run(robot, "shy", (2.0, 0.0), 8.0)
    default, _, _ = run(robot, "default", (2.0, 0.0), 8.0)
    assert np.mean(np.abs(shy.axes[:, 4])) > np.mean(np.abs(default.axes[:, 4])) + 0.2  # head.yaw off the person


def test_commands_are_human_like(robot):
    cmds, _, _ = run(robot, "happy", (2.0, 1.0), 20.0, seed=3)
    d = np.diff(cmds.axes, axis=0) / DT
    assert np.abs(d).max() < 25.0  # a thumb, not a step function
    assert (cmds.axes != 0).any(axis=0)[[0, 2, 3, 4]].all()
    assert set(np.unique(cmds.mode)) <= {0, 1}
    ids = cmds.behavior[cmds.behavior > 0]
    assert len(ids) < 0.02 * len(cmds)  # rare events, as in real data
    for i in np.flatnonzero(cmds.behavior):
        assert "happy" in behavior(BEHAVIOR_NAMES[cmds.behavior[i]]).moods


def test_every_mood_uses_only_its_catalog_behaviors():
    for mood, pol in POLICIES.items():
        for name in pol.behaviors:
            assert mood in behavior(name).moods
