"""Locomotion pieces: closed-form leg IK, ZMP preview control, the gait planner."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from embodiments.bdx.model import LEG_JOINTS, SHANK, SIDES, THIGH, build_biped
from embodiments.locomotion.gait import GaitConfig, GaitPlanner, StepCommand
from embodiments.locomotion.leg_ik import solve_leg
from embodiments.locomotion.preview import PreviewController, preview_gains


def test_leg_ik_inverts_mujoco_forward_kinematics():
    model = build_biped().compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(100):
        data.qpos[:] = 0
        data.qpos[:3] = rng.normal(size=3) * 0.3
        q = rng.normal(size=4)
        data.qpos[3:7] = q / np.linalg.norm(q)
        truth = {}
        for s in SIDES:
            vals = [rng.uniform(-0.4, 0.4), rng.uniform(-0.3, 0.3), rng.uniform(-1.0, 0.5), rng.uniform(0.1, 1.8),
                    rng.uniform(-0.6, 0.6), rng.uniform(-0.3, 0.3)]
            for j, v in zip(LEG_JOINTS, vals):
                data.qpos[model.joint(f"{s}_{j}").qposadr[0]] = v
            truth[s] = np.array(vals)
        mujoco.mj_kinematics(model, data)
        Rp = data.xmat[model.body("torso").id].reshape(3, 3)
        for s in SIDES:
            hip = data.xpos[model.body(f"{s}_thigh").id]
            ankle = data.xpos[model.body(f"{s}_foot").id]
            Rf = data.xmat[model.body(f"{s}_foot").id].reshape(3, 3)
            sol = solve_leg(hip, Rp, ankle, Rf, THIGH, SHANK)
            assert sol.reachable
            worst = max(worst, float(np.abs(sol.q - truth[s]).max()))
    assert worst < 1e-9


def test_leg_ik_out_of_reach_is_flagged():
    sol = solve_leg(np.array([0, 0, 1.0]), np.eye(3), np.zeros(3), np.eye(3), THIGH, SHANK, min_knee=0.2)
    assert not sol.reachable and sol.q[3] == pytest.approx(0.2)


def test_preview_control_tracks_a_zmp_step_with_anticipation():
    g = preview_gains(0.01, 0.38)
    pc = PreviewController(g, np.zeros(2))
    n = g.horizon
    ref = np.zeros((600 + n + 1, 2))
    ref[200:, 0] = 0.1
    zmp = []
    for k in range(600):
        pc.step(ref[k:k + n + 1])
        zmp.append(pc.zmp.copy())
    zmp = np.array(zmp)
    assert abs(zmp[-1, 0] - 0.1) < 1e-3 and abs(pc.state[0, 0] - 0.1) < 1e-3  # settles on the new support
    assert zmp[150:200, 0].min() < -1e-3  # moves before the step: the preview anticipates
    assert np.abs(zmp[:, 1]).max() < 1e-9  # axes independent


def run_gait(cmd: StepCommand, seconds: float, walk: bool = True, planner: GaitPlanner | None = None):
    gp = planner or GaitPlanner(GaitConfig(), 0.01, 120)
    gp.set_command(cmd, walk)
    out = []
    for _ in range(int(seconds / 0.01)):
        out.append(gp.update())
    return gp, out


@pytest.mark.parametrize("cmd", [StepCommand(0.3), StepCommand(-0.2), StepCommand(0, 0.12), StepCommand(0, -0.12),
                                 StepCommand(0, 0, 0.8), StepCommand(0.2, 0.05, -0.5, 1.0)])
def test_feet_never_cross_and_the_plan_moves_with_the_command(cmd):
    _gp, out = run_gait(cmd, 6.0)
    for t in out:
        yaw = t.left[3]
        rel = t.left[:2] - t.right[:2]
        lateral = -np.sin(yaw) * rel[0] + np.cos(yaw) * rel[1]
        assert lateral > 0.1, "left foot must stay left of the right foot"
    mid0 = 0.5 * (out[50].left[:2] + out[50].right[:2])
    mid1 = 0.5 * (out[-1].left[:2] + out[-1].right[:2])
    if abs(cmd.vx) > 0:
        assert np.sign(mid1[0] - mid0[0]) == np.sign(cmd.vx)
    if abs(cmd.vy) > 0 and cmd.vx == 0:
        assert np.sign(mid1[1] - mid0[1]) == np.sign(cmd.vy)


def test_zmp_reference_is_continuous_through_steps_and_a_stop():
    gp, out = run_gait(StepCommand(0.3, 0.05, 0.3), 3.0)
    _gp2, out2 = run_gait(StepCommand(0.3, 0.05, 0.3), 3.0, walk=False, planner=gp)
    zmp = np.array([t.zmp for t in out + out2])
    jumps = np.linalg.norm(np.diff(zmp, axis=0), axis=1)
    # a double support moves the ZMP ~0.12 m over 6 ticks with a smoothstep (peak slope 1.5x): ~0.04 m a
    # tick at most; a discontinuity (the stop bug this guards against) was a 0.1 m jump in one tick
    assert jumps.max() < 0.05, f"ZMP reference jumps by {jumps.max():.3f} m in one tick"
    assert not gp.walking  # it came to a stand ...
    final = out2[-1]
    assert abs(final.left[3] - final.right[3]) < 1e-6  # ... with the feet square
    assert np.hypot(*(final.left[:2] - final.right[:2])) == pytest.approx(GaitConfig().spacing, abs=1e-6)
    assert np.allclose(final.zmp, gp.midpoint_zmp())


def test_preview_reference_matches_what_happens():
    """The ZMP reference the planner previews for the future is the one it later follows."""
    gp = GaitPlanner(GaitConfig(), 0.01, 120)
    gp.set_command(StepCommand(0.25, 0.0, 0.2), True)
    gp.update()
    predicted = gp.zmp_preview().copy()
    actual = [gp.zmp_preview()[0].copy()]
    for _ in range(120):
        gp.update()
        actual.append(gp.zmp_preview()[0].copy())
    np.testing.assert_allclose(np.array(actual), predicted, atol=1e-9)
