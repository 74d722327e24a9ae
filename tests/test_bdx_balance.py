"""The bdx balance paths (docs/bdx.md, "Balance"): re-anchoring that never drops a drift, the velocity lead
only while stepping, the smoothed stand posture, and short runs of the motions that used to fell it."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from embodiments.bdx.adapter import Bdx
from embodiments.mujoco_adapter import center_pose
from embodiments.stand_drift import long_stand
from interface import NEUTRAL, CommandFrame, channel_index


def _stand(robot: Bdx, seconds: float = 1.0) -> None:
    for _ in range(int(seconds * 50)):
        robot.apply(CommandFrame(robot.t, NEUTRAL.copy(), "stand"))
        robot.step()


def _plan_pose(c, side: str = "left") -> np.ndarray:
    return c.gait.feet[side].copy()


def test_reanchor_takes_up_a_large_drift_in_bounded_moves():
    """A plan 0.12 m and 0.4 rad away from the measured foot is moved toward it by at most reanchor_max and
    reanchor_max_yaw per anchor, and lands on it; before, any correction beyond 5 cm / 0.3 rad was dropped
    and the plan stayed lost."""
    robot = Bdx()
    c = robot.controller
    cfg = c.cfg
    planned = _plan_pose(c)
    measured = planned + np.array([0.09, -0.08, 0.4])
    moves = []
    for _ in range(6):
        before = _plan_pose(c)
        c._move_plan(before, measured)
        after = _plan_pose(c)
        moves.append((np.hypot(*(after[:2] - before[:2])), abs(after[2] - before[2])))
    assert all(d <= cfg.reanchor_max + 1e-9 and y <= cfg.reanchor_max_yaw + 1e-9 for d, y in moves), moves
    np.testing.assert_allclose(_plan_pose(c), measured, atol=1e-9)
    # the rest of the plan moved rigidly with it: the feet keep their spacing
    assert np.hypot(*(c.gait.feet["left"][:2] - c.gait.feet["right"][:2])) == pytest.approx(cfg.gait.spacing)


def test_reanchor_far_from_the_world_origin_still_corrects_small_drifts():
    """The limit is on the anchor's own move, not on the transform about the world origin (30 m away, a
    0.02 rad correction is a 0.6 m translation of that transform; it used to be refused)."""
    robot = Bdx()
    robot.reset(0, root_pose=center_pose(30.0, -4.0, 1.0))
    c = robot.controller
    planned = _plan_pose(c)
    measured = planned + np.array([0.004, -0.003, 0.02])
    c._move_plan(planned, measured)
    np.testing.assert_allclose(_plan_pose(c), measured, atol=1e-9)


def test_velocity_lead_only_while_stepping():
    robot = Bdx()
    c = robot.controller
    _stand(robot)
    robot.apply(CommandFrame(robot.t, {"torso.pitch": 1.0}, "stand"))
    robot.step()
    ctrl = robot.data.ctrl[c._act]
    np.testing.assert_allclose(ctrl, np.clip(c.q_target, c._lo, c._hi))
    for _ in range(60):
        robot.apply(CommandFrame(robot.t, {"walk.vx": 0.6}, "walk"))
        robot.step()
    assert np.abs(robot.data.ctrl[c._act] - c.q_target).max() > 1e-4  # the swing leg leads its targets


def test_stand_posture_moves_smoothly_between_50_hz_commands():
    """A torso-pitch ramp arriving at 50 Hz moves the body on every 100 Hz tick (no staircase)."""
    robot = Bdx()
    c = robot.controller
    _stand(robot)
    increments = []
    for k in range(50):
        robot.apply(CommandFrame(robot.t, {"torso.pitch": 0.02 * k}, "stand"))
        for i in range(robot.substeps):
            if i % robot.ctrl_every == 0:
                before = c._posture[0]
                c.update(robot.data)
                increments.append(c._posture[0] - before)
            mujoco.mj_step(robot.model, robot.data)
    inc = np.array(increments[20:])
    assert inc.min() > 0.2 * inc.max(), inc  # every tick moves; followed directly, every other tick would not


def test_squats_with_leaning_keep_the_feet_planted():
    """Full-range head.height squats (0.2 Hz) with torso roll and pitch: the feet stay within 3 mm (with the
    old height range and velocity lead they slid 8-200 mm in the same 20 s)."""
    robot = Bdx()
    _stand(robot)
    start = robot.foot_positions()[:, :2].copy()
    for k in range(20 * 50):
        axes = NEUTRAL.copy()
        v = np.sin(2 * np.pi * 0.2 * k * 0.02)
        for name in ("head.height", "torso.roll", "torso.pitch"):
            axes[channel_index(name)] = v
        robot.apply(CommandFrame(robot.t, axes, "stand"))
        assert not robot.step().fallen
    assert np.hypot(*(robot.foot_positions()[:, :2] - start).T).max() < 0.003


def test_long_stand_probe_reports_the_feet():
    robot = Bdx()
    r = long_stand(robot, seconds=12.0, seed=0, clip_every=4.0)
    assert not r.fell and len(r.foot_drift_m) == 2 and len(r.clips) >= 2
    assert r.max_foot_drift_m < 0.01
    assert set(r.to_dict()) == {"seconds", "fell", "foot_drift_m", "max_foot_drift_m", "clips"}


@pytest.mark.parametrize("energy", [0.0, 1.0])
def test_sustained_fastest_turn_while_walking_fastest_does_not_fell_bdx(energy):
    """Full forward speed with full turn for 14 s: before the balance fix bdx fell after 10.5 s at energy 0."""
    robot = Bdx()
    _stand(robot)
    for _ in range(14 * 50):
        robot.apply(CommandFrame(robot.t, {"walk.vx": 1.0, "walk.yaw_rate": -1.0, "gait.energy": energy}, "walk"))
        assert not robot.step().fallen


def test_turn_reversal_at_full_speed_does_not_fell_bdx():
    robot = Bdx()
    _stand(robot)
    for k in range(8):
        s = 1.0 if k % 2 == 0 else -1.0
        for _ in range(75):
            robot.apply(CommandFrame(robot.t, {"walk.vx": s, "walk.yaw_rate": -s, "walk.vy": s}, "walk"))
            assert not robot.step().fallen


def test_stress_turn_probe_is_in_the_check_at_full_ranges_with_both_energies():
    from embodiments.check import probes, stress_turn_segments, with_energy

    robot = Bdx()
    names = [p.name for p in probes(robot)]
    assert "stress_turn" in names
    segs = stress_turn_segments()
    energies = {a["gait.energy"] for _, a, _, _ in segs}
    assert energies == {0.0, 1.0}
    assert any(a.get("walk.vx") == 1.0 and abs(a.get("walk.yaw_rate", 0.0)) == 1.0 for _, a, _, _ in segs)
    held = with_energy(((1.0, {"walk.vx": 0.5, "gait.energy": 0.3}, "walk", None), (1.0, {}, "stand", None)), 1.0)
    assert held[0][1]["gait.energy"] == 1.0 and "gait.energy" not in held[1][1]
