"""Visible motion features and the scripted observers, on motions made up by hand."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from interface import CHANNEL_NAMES, quat_from_yaw
from interface.timing import DT
from studies.features import FEATURE_NAMES, Motion, features, from_rollout, windows
from studies.observers import train_mood_observer, two_sample
from studies.stats import proportion


def _motion(speed=1.0, pitch=0.0, seconds=10.0, human_dist=2.0, events=(), noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    n = round(seconds / DT)
    x = speed * DT * np.arange(n) + noise * rng.normal(size=n).cumsum() * DT
    robot = np.zeros((n, 7))
    robot[:, 0] = x
    robot[:, 3:] = quat_from_yaw(0.0)
    human = robot.copy()
    human[:, 0] += human_dist
    axes = np.zeros((n, 10))
    axes[:, CHANNEL_NAMES.index("head.pitch")] = pitch + noise * rng.normal(size=n)
    return Motion(robot, human, axes, np.zeros(n, bool), tuple(events))


def test_features_by_hand():
    f = dict(zip(FEATURE_NAMES, features(_motion(speed=0.5, pitch=-0.4, events=((10, "dance"), (99, "nod"))))))
    assert f["speed_mean"] == pytest.approx(0.5) and f["distance_mean"] == pytest.approx(2.0)
    assert f["facing_error_mean"] == pytest.approx(0.0, abs=1e-6) and f["facing_fraction"] == 1.0
    assert f["path_directness"] == pytest.approx(1.0) and f["head.pitch_mean"] == pytest.approx(-0.4)
    assert f["behaviors_per_min"] == pytest.approx(12.0) and f["dance_per_min"] == pytest.approx(6.0)
    assert f["approach_rate"] == pytest.approx(0.0)


def test_windows_and_rollout_conversion():
    m = _motion(seconds=10.0, events=((260, "nod"),))
    ws = windows(m, 4.0, 2.0)
    assert len(ws) == 4 and all(len(w) == 200 for w in ws) and ws[1].events == ((160, "nod"),)
    assert windows(_motion(seconds=1.0), 4.0) == []
    r = SimpleNamespace(robot_poses=m.robot, human_poses=m.human, axes=m.axes, modes=("stand",) * len(m),
                        behaviors=((5.2, "nod"),))
    back = from_rollout(r)
    assert back.events == ((260, "nod"),) and back.stand.all()


def test_the_mood_observer_learns_visible_differences():
    moods = {"happy": (1.2, 0.2), "sad": (0.3, -0.8), "shy": (0.5, -0.5)}
    ms, labels, groups = [], [], []
    for g, (mood, (speed, pitch)) in enumerate(moods.items()):
        for k in range(6):
            ms.append(_motion(speed, pitch, noise=0.3, seed=10 * g + k))
            labels.append(mood)
            groups.append(f"{mood}{k // 2}")
    obs = train_mood_observer(ms, labels, groups)
    assert obs.cv_accuracy > 0.9 and obs.labels == ("happy", "sad", "shy")
    assert obs.predict([_motion(1.1, 0.1, noise=0.3, seed=99)]) == ["happy"]
    assert obs.predict_proba([_motion(0.3, -0.8)]).argmax() == 1


def test_the_discriminator_is_at_chance_on_one_distribution_and_perfect_on_two():
    a = [_motion(0.8, 0.0, noise=0.5, seed=i) for i in range(16)]
    same = [_motion(0.8, 0.0, noise=0.5, seed=100 + i) for i in range(16)]
    groups = [i // 2 for i in range(16)]
    t = two_sample(a, same, groups, groups)
    ci = proportion(t.correct, t.n, 0.5).ci
    assert t.n == 32 and ci[0] < 0.5 < ci[1]
    other = [_motion(1.6, -0.5, noise=0.5, seed=200 + i) for i in range(16)]
    assert two_sample(a, other, groups, groups).accuracy == 1.0


def test_the_motion_feature_set_ignores_commanded_body_channels():
    from studies.features import FEATURE_SETS
    from studies.observers import ObserverConfig

    assert "head.pitch_mean" not in FEATURE_SETS["motion"] and "speed_mean" in FEATURE_SETS["motion"]
    a = [_motion(0.8, 0.0, noise=0.3, seed=i) for i in range(12)]
    b = [_motion(0.8, -0.9, noise=0.3, seed=50 + i) for i in range(12)]  # differ only in head pitch
    groups = [i // 2 for i in range(12)]
    assert two_sample(a, b, groups, groups).accuracy == 1.0
    t = two_sample(a, b, groups, groups, ObserverConfig(features="motion"))
    assert proportion(t.correct, t.n, 0.5).ci[0] < 0.5 and all(not n.startswith("head") for n, _ in t.cues)
    with pytest.raises(ValueError, match="unknown feature set"):
        two_sample(a, b, groups, groups, ObserverConfig(features="eyes"))


def _with_head(m, yaw=0.0, pitch=0.0, height=0.5, seed=0, noise=0.0):
    """``m`` with an executed head pose: ``yaw``, ``pitch`` (rad) relative to the root, ``height`` (m)."""
    from dataclasses import replace

    rng = np.random.default_rng(seed)
    n = len(m)
    y, p = yaw + noise * rng.normal(size=n), pitch + noise * rng.normal(size=n)
    qz = np.stack([np.cos(y / 2), 0 * y, 0 * y, np.sin(y / 2)], 1)
    qy = np.stack([np.cos(p / 2), 0 * p, np.sin(p / 2), 0 * p], 1)
    w1, x1, y1, z1 = qz.T  # qz * qy (root yaw 0): yaw then pitch, ZYX
    w2, x2, y2, z2 = qy.T
    q = np.stack([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                  w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2], 1)
    head = np.concatenate([m.robot[:, :3] + [0.0, 0.0, height], q], 1)
    return replace(m, head=head)


def test_body_features_read_the_executed_head_pose_relative_to_the_root():
    from studies.features import BODY_FEATURE_NAMES, body_features

    m = _with_head(_motion(seconds=4.0), yaw=0.3, pitch=-0.2, height=0.45)
    f = dict(zip(BODY_FEATURE_NAMES, body_features(m)))
    assert f["head_rel_yaw_mean"] == pytest.approx(0.3) and f["head_rel_pitch_mean"] == pytest.approx(-0.2)
    assert f["head_rel_roll_mean"] == pytest.approx(0.0, abs=1e-9) and f["head_z_mean"] == pytest.approx(0.45)
    assert f["root_pitch_mean"] == pytest.approx(0.0, abs=1e-9) and f["head_rel_yaw_std"] == pytest.approx(0.0, abs=1e-9)
    # relative to the root: turning the whole robot does not change the head's angles
    turned = m.robot.copy()
    turned[:, 3:] = quat_from_yaw(1.0)
    from dataclasses import replace

    from interface import quat_mul
    head = m.head.copy()
    head[:, 3:] = np.array([quat_mul(quat_from_yaw(1.0), q) for q in m.head[:, 3:]])
    g = dict(zip(BODY_FEATURE_NAMES, body_features(replace(m, robot=turned, head=head))))
    assert g["head_rel_yaw_mean"] == pytest.approx(0.3) and g["head_rel_pitch_mean"] == pytest.approx(-0.2)
    assert len(windows(m, 2.0)[1].head) == round(2.0 / DT)  # windows cut the head poses with the rest
    assert features(m, body=True).shape == (len(FEATURE_NAMES) + len(BODY_FEATURE_NAMES),)
    with pytest.raises(ValueError, match="executed head poses"):
        body_features(_motion(seconds=2.0))


def test_the_body_feature_set_sees_the_executed_posture_not_the_commands():
    from studies.features import FEATURE_SETS
    from studies.observers import ObserverConfig

    assert not any(n.startswith(("head.", "torso.", "gait.")) for n in FEATURE_SETS["body"])
    groups = [i // 2 for i in range(12)]
    cfg = ObserverConfig(features="body")
    # commanded head pitch differs, the executed head the same: the body observer cannot tell
    a = [_with_head(_motion(0.8, 0.0, noise=0.3, seed=i), noise=0.05, seed=i) for i in range(12)]
    b = [_with_head(_motion(0.8, -0.9, noise=0.3, seed=50 + i), noise=0.05, seed=50 + i) for i in range(12)]
    t = two_sample(a, b, groups, groups, cfg)
    assert proportion(t.correct, t.n, 0.5).ci[0] < 0.5
    # the executed head pitched down: it can
    c = [_with_head(_motion(0.8, 0.0, noise=0.3, seed=90 + i), pitch=-0.5, noise=0.05, seed=90 + i) for i in range(12)]
    assert two_sample(a, c, groups, groups, cfg).accuracy == 1.0


def test_channels_the_robot_ignores_read_as_neutral_for_the_observers():
    m = _motion(seconds=2.0)
    axes = m.axes.copy()
    axes[:, CHANNEL_NAMES.index("head.height")] = 0.3  # commanded by a model that does not know the robot
    axes[:, CHANNEL_NAMES.index("head.yaw")] = -0.2
    r = SimpleNamespace(robot_poses=m.robot, human_poses=m.human, axes=axes, modes=("stand",) * len(m),
                        behaviors=())
    visible = np.array([name != "head.height" for name in CHANNEL_NAMES])  # g1: no head height
    seen = dict(zip(FEATURE_NAMES, features(from_rollout(r, visible))))
    assert seen["head.height_mean"] == 0.0 and seen["head.yaw_mean"] == pytest.approx(-0.2)
    assert dict(zip(FEATURE_NAMES, features(from_rollout(r))))["head.height_mean"] == pytest.approx(0.3)
