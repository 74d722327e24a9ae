"""Quaternions, headings and the robot-heading frame, checked by hand and against MuJoCo."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from interface.errors import ValidationError
from interface.poses import (
    POSE_DIM,
    POSE_FIELDS,
    QUAT_NORM_TOL,
    canonical_quat,
    check_poses,
    from_heading_frame,
    heading_frame,
    normalize_quat,
    quat_conj,
    quat_from_axis_angle,
    quat_from_yaw,
    quat_mul,
    quat_rotate,
    to_heading_frame,
    wrap_angle,
    yaw_of,
)

N_RANDOM = 200


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _random_quats(n: int, seed: int = 0) -> np.ndarray:
    q = _rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def _pose(x, y, z, q) -> np.ndarray:
    return np.concatenate([[x, y, z], np.asarray(q, dtype=float)])


def _yaw_pose(x, y, z, yaw) -> np.ndarray:
    return _pose(x, y, z, [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)])


def _same_rotation(a, b, atol=1e-10) -> bool:
    a = np.asarray(a)
    b = np.asarray(b)
    return np.allclose(a, b, atol=atol) or np.allclose(a, -b, atol=atol)


IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def test_constants():
    assert POSE_DIM == 7
    assert POSE_FIELDS == ("x", "y", "z", "qw", "qx", "qy", "qz")


# ------------------------------------------------------------------------------- hand-derived frames


def test_to_heading_frame_robot_yaw_90():
    robot = _yaw_pose(1.0, 2.0, 0.3, math.pi / 2)
    human = _pose(1.0, 3.0, 1.7, IDENTITY)
    local = to_heading_frame(human, robot)
    # The human is 1 m along world +y = straight ahead of a robot facing +y; height kept, robot z ignored.
    np.testing.assert_allclose(local[:3], [1.0, 0.0, 1.7], atol=1e-12)
    # Identity world orientation seen from a frame yawed +90deg is a -90deg yaw.
    np.testing.assert_allclose(local[3:], canonical_quat(quat_from_yaw(-math.pi / 2)), atol=1e-12)
    assert yaw_of(local[3:]) == pytest.approx(-math.pi / 2)


def test_to_heading_frame_robot_yaw_pi():
    robot = _yaw_pose(1.0, 0.0, 0.5, math.pi)
    human = _pose(0.0, 0.0, 1.0, IDENTITY)
    local = to_heading_frame(human, robot)
    # Human at world -x of a robot facing -x: 1 m ahead.
    np.testing.assert_allclose(local[:3], [1.0, 0.0, 1.0], atol=1e-12)
    # A human on the robot's world +y side is on its right (local -y) when it faces -x.
    local2 = to_heading_frame(_pose(1.0, 2.0, 1.6, IDENTITY), robot)
    np.testing.assert_allclose(local2[:3], [0.0, -2.0, 1.6], atol=1e-12)
    # A human facing the robot (yaw 0 while the robot faces pi) has relative heading pi.
    assert abs(abs(yaw_of(local[3:])) - math.pi) < 1e-12


def test_to_heading_frame_robot_yaw_minus_90_and_offsets():
    robot = _yaw_pose(-2.0, 1.0, 0.8, -math.pi / 2)  # facing world -y
    human = _pose(-1.0, -1.0, 1.5, quat_from_yaw(-math.pi / 2))
    local = to_heading_frame(human, robot)
    # World delta (1, -2). Facing -y, ahead is -y (2 m) and left is +x (1 m).
    np.testing.assert_allclose(local[:3], [2.0, 1.0, 1.5], atol=1e-12)
    # Human faces the same way as the robot -> identity relative orientation.
    np.testing.assert_allclose(local[3:], IDENTITY, atol=1e-12)


def test_to_heading_frame_identity_robot_at_origin():
    rng = _rng(1)
    human = np.concatenate([rng.normal(size=3), _random_quats(1, 1)[0]])
    robot = _pose(0.0, 0.0, 0.7, IDENTITY)
    local = to_heading_frame(human, robot)
    np.testing.assert_allclose(local[:3], human[:3], atol=1e-12)
    np.testing.assert_allclose(local[3:], canonical_quat(human[3:]), atol=1e-12)


def test_heading_frame_keeps_human_height_and_ignores_robot_height_and_tilt():
    rng = _rng(2)
    human = np.concatenate([rng.uniform(-3, 3, size=(50, 2)), rng.uniform(0.5, 2.0, size=(50, 1)),
                            _random_quats(50, 2)], axis=-1)
    robot = np.concatenate([rng.uniform(-3, 3, size=(50, 3)), _random_quats(50, 3)], axis=-1)
    local = to_heading_frame(human, robot)
    np.testing.assert_allclose(local[:, 2], human[:, 2], atol=1e-12)
    # Changing robot height changes nothing.
    robot_high = robot.copy()
    robot_high[:, 2] += 10.0
    np.testing.assert_allclose(to_heading_frame(human, robot_high), local, atol=1e-12)
    # Horizontal distance is preserved.
    np.testing.assert_allclose(
        np.linalg.norm(local[:, :2], axis=-1), np.linalg.norm(human[:, :2] - robot[:, :2], axis=-1), atol=1e-12
    )


def test_heading_frame_ignores_robot_pitch_and_roll():
    yaw = 0.7
    level = _yaw_pose(0.5, -0.5, 0.4, yaw)
    tilt = quat_mul(quat_from_yaw(yaw), quat_mul(quat_from_axis_angle([0, 1, 0], 0.3),
                                                 quat_from_axis_angle([1, 0, 0], -0.4)))
    tilted = _pose(0.5, -0.5, 0.9, tilt)
    human = _pose(2.0, 1.0, 1.7, quat_from_yaw(0.2))
    np.testing.assert_allclose(to_heading_frame(human, tilted), to_heading_frame(human, level), atol=1e-12)
    origin, heading = heading_frame(tilted)
    np.testing.assert_allclose(origin, [0.5, -0.5, 0.0])
    assert heading == pytest.approx(yaw)


def test_heading_frame_of_batch():
    robots = np.stack([_yaw_pose(1, 2, 3, 0.0), _yaw_pose(-1, 0, 0.2, math.pi / 2)])
    origin, heading = heading_frame(robots)
    np.testing.assert_allclose(origin, [[1, 2, 0], [-1, 0, 0]])
    np.testing.assert_allclose(heading, [0.0, math.pi / 2])


def test_from_heading_frame_inverts_random_batches():
    rng = _rng(3)
    n = N_RANDOM
    human = np.concatenate([rng.uniform(-5, 5, size=(n, 3)), _random_quats(n, 4)], axis=-1)
    robot = np.concatenate([rng.uniform(-5, 5, size=(n, 3)), _random_quats(n, 5)], axis=-1)
    local = to_heading_frame(human, robot)
    back = from_heading_frame(local, robot)
    np.testing.assert_allclose(back[:, :3], human[:, :3], atol=1e-10)
    np.testing.assert_allclose(back[:, 3:], canonical_quat(human[:, 3:]), atol=1e-10)
    # And the other way round.
    np.testing.assert_allclose(to_heading_frame(from_heading_frame(local, robot), robot), local, atol=1e-10)
    # Output quaternions are canonical.
    assert (local[:, 3] >= 0).all() and (back[:, 3] >= 0).all()


def test_heading_frame_broadcasts_single_robot_over_batch():
    rng = _rng(4)
    human = np.concatenate([rng.normal(size=(10, 3)), _random_quats(10, 6)], axis=-1)
    robot = _yaw_pose(0.3, 0.4, 0.5, 1.1)
    batched = to_heading_frame(human, robot)
    each = np.stack([to_heading_frame(h, robot) for h in human])
    np.testing.assert_allclose(batched, each, atol=1e-14)
    assert batched.shape == (10, 7)
    # Leading dims (T, N, 7) as well.
    h3 = human.reshape(2, 5, 7)
    r3 = np.broadcast_to(robot, (2, 5, 7))
    np.testing.assert_allclose(to_heading_frame(h3, r3), batched.reshape(2, 5, 7), atol=1e-14)


def test_to_heading_frame_matches_matrix_formula():
    rng = _rng(5)
    for _ in range(20):
        yaw = rng.uniform(-math.pi, math.pi)
        rp = rng.normal(size=3)
        hp = rng.normal(size=3)
        local = to_heading_frame(_pose(*hp, IDENTITY), _yaw_pose(*rp, yaw))
        c, s = math.cos(yaw), math.sin(yaw)
        rz_t = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        expected = rz_t @ (hp - np.array([rp[0], rp[1], 0.0]))
        np.testing.assert_allclose(local[:3], expected, atol=1e-12)


# -------------------------------------------------------------------------------------------- yaw


@pytest.mark.parametrize("yaw", [0.0, 0.3, -0.3, 1.5, -2.9, 3.1])
@pytest.mark.parametrize("pitch,roll", [(0.0, 0.0), (0.4, 0.0), (0.0, -0.6), (-1.2, 0.9), (1.4, 2.5)])
def test_yaw_of_pitched_rolled_body(yaw, pitch, roll):
    # Intrinsic z-y-x: yaw about z, then pitch about the new y, then roll about the new x.
    q = quat_mul(
        quat_from_axis_angle([0, 0, 1], yaw),
        quat_mul(quat_from_axis_angle([0, 1, 0], pitch), quat_from_axis_angle([1, 0, 0], roll)),
    )
    assert wrap_angle(yaw_of(q) - yaw) == pytest.approx(0.0, abs=1e-12)
    # Equal to the heading of the body x axis projected on the ground.
    x_axis = quat_rotate(q, [1.0, 0.0, 0.0])
    assert wrap_angle(yaw_of(q) - math.atan2(x_axis[1], x_axis[0])) == pytest.approx(0.0, abs=1e-12)


def test_yaw_of_sign_invariant_and_batched():
    q = _random_quats(50, 7)
    np.testing.assert_allclose(yaw_of(q), yaw_of(-q), atol=1e-14)
    assert yaw_of(q).shape == (50,)
    yaws = np.linspace(-3.0, 3.0, 13)
    np.testing.assert_allclose(yaw_of(quat_from_yaw(yaws)), yaws, atol=1e-12)


def test_wrap_angle():
    np.testing.assert_allclose(wrap_angle([0.0, math.pi / 2, 3 * math.pi, -3 * math.pi / 2, 2 * math.pi]),
                               [0.0, math.pi / 2, -math.pi, math.pi / 2, 0.0], atol=1e-12)
    a = wrap_angle(_rng(8).uniform(-50, 50, size=1000))
    assert (a >= -math.pi).all() and (a < math.pi).all()


# ---------------------------------------------------------------------------------- canonical sign


def test_canonical_quat_sign():
    q = _random_quats(N_RANDOM, 9)
    c = canonical_quat(q)
    assert (c[:, 0] >= 0).all()
    assert all(_same_rotation(a, b) for a, b in zip(c, q))
    np.testing.assert_array_equal(canonical_quat(-q), c)
    np.testing.assert_array_equal(canonical_quat([-1.0, 0, 0, 0]), IDENTITY)


def test_canonical_quat_w_zero_first_nonzero_positive():
    np.testing.assert_array_equal(canonical_quat([0.0, -1.0, 0.0, 0.0]), [0.0, 1.0, 0.0, 0.0])
    np.testing.assert_array_equal(canonical_quat([0.0, 0.0, -0.6, 0.8]), [0.0, 0.0, 0.6, -0.8])
    np.testing.assert_array_equal(canonical_quat([0.0, 0.0, 0.0, -1.0]), [0.0, 0.0, 0.0, 1.0])
    np.testing.assert_array_equal(canonical_quat([0.0, 0.6, -0.8, 0.0]), [0.0, 0.6, -0.8, 0.0])


def test_quat_helpers_return_canonical():
    assert (quat_from_yaw(np.linspace(-2 * math.pi, 2 * math.pi, 25))[:, 0] >= 0).all()
    axes = _rng(10).normal(size=(100, 3))
    angles = _rng(11).uniform(-4 * math.pi, 4 * math.pi, size=100)
    assert (quat_from_axis_angle(axes, angles)[:, 0] >= 0).all()
    assert (normalize_quat(-_random_quats(100, 12))[:, 0] >= 0).all()


# ------------------------------------------------------------------------------------------ normalize


def test_normalize_quat_rescales_without_tol():
    q = normalize_quat([2.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(q, IDENTITY)
    q = normalize_quat([0.0, 0.0, 0.0, -3.0])
    np.testing.assert_array_equal(q, [0.0, 0.0, 0.0, 1.0])
    r = normalize_quat(_rng(13).normal(size=(20, 4)))
    np.testing.assert_allclose(np.linalg.norm(r, axis=-1), 1.0, atol=1e-14)


def test_normalize_quat_with_tol():
    ok = np.array([1.0 + 0.5 * QUAT_NORM_TOL, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(normalize_quat(ok, tol=QUAT_NORM_TOL), IDENTITY)
    with pytest.raises(ValidationError) as ei:
        normalize_quat([1.1, 0.0, 0.0, 0.0], tol=1e-3, where="mocap frame 4")
    assert ei.value.field == "quaternion"
    assert "norm 1.1" in str(ei.value)
    assert ei.value.where == "mocap frame 4"
    batch = np.tile(IDENTITY, (5, 1))
    batch[3] *= 0.5
    with pytest.raises(ValidationError) as ei:
        normalize_quat(batch, tol=1e-3)
    assert "index (3,)" in ei.value.where
    assert ei.value.value == [0.5, 0.0, 0.0, 0.0]


def test_normalize_quat_errors():
    with pytest.raises(ValidationError, match="zero norm"):
        normalize_quat([0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValidationError, match="not finite"):
        normalize_quat([math.nan, 0.0, 0.0, 1.0])
    with pytest.raises(ValidationError, match="shape"):
        normalize_quat([1.0, 0.0, 0.0])


# -------------------------------------------------------------------------------- against MuJoCo


def test_quat_mul_matches_mujoco():
    a = _random_quats(N_RANDOM, 14)
    b = _random_quats(N_RANDOM, 15)
    ours = quat_mul(a, b)
    for i in range(N_RANDOM):
        res = np.zeros(4)
        mujoco.mju_mulQuat(res, a[i], b[i])
        np.testing.assert_allclose(ours[i], res, atol=1e-12)


def test_quat_mul_order_is_b_then_a():
    a = quat_from_axis_angle([0, 0, 1], math.pi / 2)
    b = quat_from_axis_angle([1, 0, 0], math.pi / 2)
    v = np.array([0.0, 1.0, 0.0])
    np.testing.assert_allclose(quat_rotate(quat_mul(a, b), v), quat_rotate(a, quat_rotate(b, v)), atol=1e-12)
    # b (about x) sends y to z; a (about z) keeps z.
    np.testing.assert_allclose(quat_rotate(quat_mul(a, b), v), [0.0, 0.0, 1.0], atol=1e-12)


def test_quat_rotate_matches_mujoco():
    q = _random_quats(N_RANDOM, 16)
    v = _rng(17).normal(size=(N_RANDOM, 3))
    ours = quat_rotate(q, v)
    for i in range(N_RANDOM):
        res = np.zeros(3)
        mujoco.mju_rotVecQuat(res, v[i], q[i])
        np.testing.assert_allclose(ours[i], res, atol=1e-12)
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q[i])
        np.testing.assert_allclose(ours[i], mat.reshape(3, 3) @ v[i], atol=1e-12)


def test_quat_conj_matches_mujoco():
    q = _random_quats(N_RANDOM, 18)
    ours = quat_conj(q)
    for i in range(N_RANDOM):
        res = np.zeros(4)
        mujoco.mju_negQuat(res, q[i])
        np.testing.assert_allclose(ours[i], res, atol=0)
    np.testing.assert_allclose(quat_mul(q, ours), np.tile(IDENTITY, (N_RANDOM, 1)), atol=1e-12)


def test_quat_from_axis_angle_matches_mujoco():
    rng = _rng(19)
    axes = rng.normal(size=(N_RANDOM, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    angles = rng.uniform(-2 * math.pi, 2 * math.pi, size=N_RANDOM)
    ours = quat_from_axis_angle(axes, angles)
    for i in range(N_RANDOM):
        res = np.zeros(4)
        mujoco.mju_axisAngle2Quat(res, axes[i], angles[i])
        np.testing.assert_allclose(ours[i], canonical_quat(res), atol=1e-12)
        if abs(angles[i]) < math.pi:
            np.testing.assert_allclose(ours[i], res, atol=1e-12)  # no sign flip needed


def test_quat_from_axis_angle_normalizes_axis():
    np.testing.assert_allclose(quat_from_axis_angle([0, 0, 5.0], 1.0), quat_from_yaw(1.0), atol=1e-14)


def test_yaw_of_matches_mujoco_matrix():
    q = _random_quats(N_RANDOM, 20)
    ours = yaw_of(q)
    for i in range(N_RANDOM):
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, q[i])
        r = mat.reshape(3, 3)
        assert wrap_angle(ours[i] - math.atan2(r[1, 0], r[0, 0])) == pytest.approx(0.0, abs=1e-10)


def test_to_heading_frame_matches_mujoco_composition():
    rng = _rng(21)
    for i in range(50):
        robot = np.concatenate([rng.normal(size=3), _random_quats(1, 100 + i)[0]])
        human = np.concatenate([rng.normal(size=3), _random_quats(1, 200 + i)[0]])
        mat = np.zeros(9)
        mujoco.mju_quat2Mat(mat, robot[3:])
        r = mat.reshape(3, 3)
        yaw = math.atan2(r[1, 0], r[0, 0])
        qh = np.zeros(4)
        mujoco.mju_axisAngle2Quat(qh, np.array([0.0, 0.0, 1.0]), yaw)
        qh_inv = np.zeros(4)
        mujoco.mju_negQuat(qh_inv, qh)
        pos = np.zeros(3)
        mujoco.mju_rotVecQuat(pos, human[:3] - np.array([robot[0], robot[1], 0.0]), qh_inv)
        quat = np.zeros(4)
        mujoco.mju_mulQuat(quat, qh_inv, human[3:])
        local = to_heading_frame(human, robot)
        np.testing.assert_allclose(local[:3], pos, atol=1e-10)
        np.testing.assert_allclose(local[3:], canonical_quat(quat), atol=1e-10)


# ---------------------------------------------------------------------------------------- check_poses


def test_check_poses_accepts_and_normalizes():
    rng = _rng(22)
    poses = np.concatenate([rng.normal(size=(10, 3)), -_random_quats(10, 23)], axis=-1)
    poses[:, 3:] *= 1.0 + 1e-4  # within tolerance
    before = poses.copy()
    out = check_poses(poses, "robot_pose")
    np.testing.assert_array_equal(poses, before)  # input not modified in place
    assert out.shape == (10, 7) and out.dtype == np.float64
    np.testing.assert_array_equal(out[:, :3], poses[:, :3])
    np.testing.assert_allclose(np.linalg.norm(out[:, 3:], axis=-1), 1.0, atol=1e-14)
    assert (out[:, 3] >= 0).all()


@pytest.mark.parametrize("k", range(7))
def test_check_poses_names_field_of_nan(k):
    poses = np.tile(_pose(0.0, 0.0, 1.7, IDENTITY), (4, 1))
    poses[2, k] = math.nan
    with pytest.raises(ValidationError) as ei:
        check_poses(poses, "human_pose", where="episode 5")
    e = ei.value
    assert e.field == f"human_pose.{POSE_FIELDS[k]}"
    assert str(e).startswith(f"human_pose.{POSE_FIELDS[k]}=nan")
    assert "episode 5" in e.where and "index (2,)" in e.where


def test_check_poses_nan_qw_single_pose():
    with pytest.raises(ValidationError) as ei:
        check_poses(_pose(0.0, 0.0, 1.7, [math.nan, 0, 0, 0]), "human_pose")
    assert ei.value.field == "human_pose.qw"
    assert ei.value.where is None


def test_check_poses_inf_position():
    with pytest.raises(ValidationError) as ei:
        check_poses(_pose(math.inf, 0.0, 0.0, IDENTITY), "robot_pose")
    assert ei.value.field == "robot_pose.x"
    assert ei.value.value == math.inf


def test_check_poses_wrong_shape_and_non_unit():
    with pytest.raises(ValidationError) as ei:
        check_poses(np.zeros((3, 6)), "human_pose")
    assert ei.value.field == "human_pose"
    with pytest.raises(ValidationError) as ei:
        check_poses(np.zeros(()), "human_pose")
    assert ei.value.field == "human_pose"
    bad = np.tile(_pose(0.0, 0.0, 1.0, IDENTITY), (3, 1))
    bad[1, 3:] = [0.9, 0.0, 0.0, 0.0]
    with pytest.raises(ValidationError) as ei:
        check_poses(bad, "human_pose", where="take 2")
    assert ei.value.field == "quaternion"
    assert "human_pose quaternion" in ei.value.where
    assert "take 2" in ei.value.where
    assert "index (1,)" in ei.value.where
