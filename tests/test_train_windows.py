"""Training windows on a hand-made episode, the train/val/test split, class weights and the fingerprint."""

from __future__ import annotations

import numpy as np
import pytest

from autoop.data.episode import Episode, EpisodeMeta, grid_times
from autoop.data.store import Dataset, DatasetWriter
from autoop.train.windows import (
    class_weights,
    data_fingerprint,
    dataset_windows,
    make_windows,
    split_episodes,
)
from factories import make_episode
from interface import CommandBatch, mood_index, quat_from_yaw, to_heading_frame
from interface.behaviors import behavior

M, N = 3, 4
T = 50
NOD, PEEK = behavior("nod").id, behavior("peek").id
LOCAL = np.array([2.0, 0.5, 1.5, 1.0, 0.0, 0.0, 0.0])  # where the human is, seen from the robot


def hand_made(mood: str = "shy", **extra) -> Episode:
    """Robot turning and drifting; the human always 2 m ahead, 0.5 m left, 1.5 m up, facing the robot's way,
    except frame 10 (untracked: holds frame 9's world pose). Channel 0 = frame index / 100; walk before
    frame 20, stand from 20 on; nod at frame 30, peek at frame 32."""
    j = np.arange(T)
    yaw = 0.02 * j
    robot = np.zeros((T, 7))
    robot[:, 0] = 1.0 + 0.01 * j
    robot[:, 1] = -0.5 + 0.02 * j
    robot[:, 2] = 0.3
    robot[:, 3:] = quat_from_yaw(yaw)
    human = np.zeros((T, 7))
    human[:, 0] = robot[:, 0] + np.cos(yaw) * LOCAL[0] - np.sin(yaw) * LOCAL[1]
    human[:, 1] = robot[:, 1] + np.sin(yaw) * LOCAL[0] + np.cos(yaw) * LOCAL[1]
    human[:, 2] = LOCAL[2]
    human[:, 3:] = quat_from_yaw(yaw)
    tracked = np.ones(T, dtype=bool)
    tracked[10] = False
    human[10] = human[9]
    axes = np.zeros((T, 10))
    axes[:, 0] = j / 100.0
    mode = np.where(j < 20, 0, 1).astype(np.int8)
    beh = np.zeros(T, dtype=np.int16)
    beh[30], beh[32] = NOD, PEEK
    meta = EpisodeMeta(mood=mood, source="test", extra=extra)
    return Episode(meta, human, robot, tracked, CommandBatch(grid_times(0.0, T), axes, mode, beh))


def test_windows_of_a_hand_made_episode():
    ep = hand_made()
    w = make_windows([ep], M, N)
    assert len(w) == T - M - N + 1
    assert w.human.shape == (len(w), M, 8) and w.past.shape == (len(w), M, 11) and w.future.shape == (len(w), N, 10)
    assert w.human.dtype == w.past.dtype == w.future.dtype == np.float32
    assert w.start[0] == M and w.start[-1] == T - N
    # each frame in its own robot's heading frame: the human is at the same local pose on every tracked frame
    rows = w.human.reshape(-1, 8)
    tracked = rows[:, 7] == 1.0
    np.testing.assert_allclose(rows[tracked, :7], np.broadcast_to(LOCAL, (int(tracked.sum()), 7)), atol=1e-5)
    # the untracked frame holds frame 9's world pose, expressed in frame 10's robot pose, tracked flag 0
    k = 12  # window whose past is frames 9, 10, 11
    i = int(np.flatnonzero(w.start == k)[0])
    assert list(w.human[i, :, 7]) == [1.0, 0.0, 1.0]
    np.testing.assert_allclose(w.human[i, 1, :7], to_heading_frame(ep.human_pose[9], ep.robot_pose[10]), atol=1e-6)
    assert not np.allclose(w.human[i, 1, :3], LOCAL[:3], atol=1e-3)
    # past = frames k-M..k-1, future = frames k..k+N-1: channel 0 carries the frame index
    for i, k in enumerate(w.start):
        np.testing.assert_allclose(w.past[i, :, 0] * 100, np.arange(k - M, k), atol=1e-4)
        np.testing.assert_allclose(w.future[i, :, 0] * 100, np.arange(k, k + N), atol=1e-4)
        assert list(w.past[i, :, 10]) == [1.0 if f < 20 else 0.0 for f in range(k - M, k)]
    assert (w.mood == mood_index("shy")).all() and (w.episode == 0).all()

    def at(k: int) -> int:
        return int(np.flatnonzero(w.start == k)[0])

    # majority mode of the future frames; a tie (2 walk, 2 stand) goes to the last frame
    assert w.mode[at(17)] == 0  # 17, 18, 19 walk, 20 stand
    assert w.mode[at(18)] == 1  # tie -> frame 21 (stand)
    assert w.mode[at(19)] == 1
    assert w.mode[at(16)] == 0
    # first behavior event in the future window
    assert w.behavior[at(26)] == 0  # 26..29
    assert w.behavior[at(27)] == NOD  # 27..30
    assert w.behavior[at(29)] == NOD  # 29..32: nod comes first
    assert w.behavior[at(31)] == PEEK  # 31..34
    assert w.behavior[at(33)] == 0


def test_stride_short_episodes_and_ids():
    ep = hand_made()
    w = make_windows([ep, hand_made(mood="default")], M, N, stride=5, episode_ids=[7, 9])
    assert list(w.start[w.episode == 7]) == list(range(M, T - N + 1, 5))
    assert (w.mood[w.episode == 9] == mood_index("default")).all()
    assert len(make_windows([ep], 30, 21)) == 0  # T < M + N: no window
    assert len(make_windows([ep], 30, 20)) == 1
    assert len(make_windows([], M, N)) == 0
    with pytest.raises(ValueError, match="stride"):
        make_windows([ep], M, N, stride=0)


def test_dataset_windows_match_the_episode_windows(tmp_path):
    with DatasetWriter(tmp_path / "ds") as writer:
        writer.add(hand_made())
        writer.add(hand_made(mood="default"))
    ds = Dataset.open(tmp_path / "ds")
    w = dataset_windows(ds, [1], M, N)
    ref = make_windows([hand_made(mood="default")], M, N)
    assert (w.episode == 1).all()
    for name in ("human", "past", "future", "behavior", "mode", "mood", "start"):
        np.testing.assert_array_equal(getattr(w, name), getattr(ref, name))


def _pool() -> list[Episode]:
    eps = [make_episode(i, n=20, mood="happy", extra={"split": "train"}) for i in range(8)]
    eps += [make_episode(10 + i, n=20, mood="default", extra={"split": "train"}) for i in range(3)]
    eps += [make_episode(20 + i, n=20, mood="happy", extra={"split": "test"}) for i in range(2)]
    eps.append(make_episode(30, n=20, mood="sad"))  # no split recorded: train
    return eps


def test_split_is_reproducible_disjoint_and_keeps_the_test_split():
    eps = _pool()
    a, b = split_episodes(eps, seed=3, val_fraction=0.25), split_episodes(eps, seed=3, val_fraction=0.25)
    assert a == b
    assert a.test == (11, 12)
    parts = [set(a.train), set(a.val), set(a.test)]
    assert sum(len(p) for p in parts) == len(eps) and set().union(*parts) == set(range(len(eps)))
    assert len([i for i in a.val if eps[i].meta.mood == "happy"]) == 2  # round(0.25 * 8)
    assert len([i for i in a.val if eps[i].meta.mood == "default"]) == 1  # at least one
    assert 13 in a.train  # a mood with one episode keeps it for training
    others = {split_episodes(eps, seed=s, val_fraction=0.25).val for s in range(6)}
    assert len(others) > 1
    assert split_episodes(eps, seed=3, val_fraction=0.0).val == ()
    with pytest.raises(ValueError, match="val_fraction"):
        split_episodes(eps, seed=3, val_fraction=1.0)


def test_class_weights():
    w = class_weights(np.array([0, 0, 0, 1]), 3)
    np.testing.assert_allclose(w, [1.0, np.sqrt(3.0), 1.0], rtol=1e-6)  # sqrt(n_max / n_c); unseen class 1
    assert w.dtype == np.float32
    np.testing.assert_allclose(class_weights(np.array([0] * 9 + [1]), 2), [1.0, 3.0], rtol=1e-6)
    np.testing.assert_allclose(class_weights(np.array([0] * 9 + [1]), 2, cap=1.5), [1.0, 1.5])
    np.testing.assert_allclose(class_weights(np.zeros(0, dtype=int), 2), [1.0, 1.0])
    with pytest.raises(ValueError, match="labels"):
        class_weights(np.array([3]), 3)
    labels = np.array([0, 1, 1, 2])
    np.testing.assert_allclose(class_weights(labels, 3, repeats=np.array([4, 1, 0, 2])),
                               class_weights(np.array([0, 0, 0, 0, 1, 2, 2]), 3))
    with pytest.raises(ValueError, match="4 labels and 3 repeats"):
        class_weights(labels, 3, repeats=np.ones(3))


def test_fingerprint_changes_with_the_data(tmp_path):
    root = tmp_path / "ds"
    with DatasetWriter(root) as writer:
        writer.add(make_episode(1, n=30))
    first = data_fingerprint(Dataset.open(root))
    assert first == data_fingerprint(Dataset.open(root)) and first.startswith("sha256:")
    with DatasetWriter(root) as writer:
        writer.add(make_episode(2, n=30))
    assert data_fingerprint(Dataset.open(root)) != first
    eps = [make_episode(1, n=30)]
    assert data_fingerprint(eps) == data_fingerprint([make_episode(1, n=30)]) != data_fingerprint([make_episode(2, n=30)])
