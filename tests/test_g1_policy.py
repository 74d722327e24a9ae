"""Unitree's G1 walking policy in NumPy: checked against policy.json's facts and against PyTorch's LSTM."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from embodiments.g1.model import LEG_JOINTS
from embodiments.g1.policy import (
    ENV_VAR,
    TENSOR_SHAPES,
    G1Policy,
    G1PolicyMissing,
    default_policy_dir,
    observation,
)

POLICY_DIR = default_policy_dir()
UNITREE_AVAILABLE = POLICY_DIR is not None and (POLICY_DIR / "policy.npz").is_file()


def synthetic_policy(folder: Path) -> Path:
    """A policy folder in the documented format (embodiments/g1/policy.py) with Unitree's published control
    facts and random weights of the right shapes: the NumPy network, the loader and the optional controller
    are tested on every clone; where Unitree's own files are configured the same tests run on them too."""
    folder.mkdir(parents=True, exist_ok=True)
    layout = [{"slice": [0, 3], "scale": 0.25}, {"slice": [3, 6], "scale": 1.0},
              {"slice": [6, 9], "scale": [2.0, 2.0, 0.25]}, {"slice": [9, 21], "scale": 1.0},
              {"slice": [21, 33], "scale": 0.05}, {"slice": [33, 45], "scale": 1.0},
              {"slice": [45, 47], "scale": 1.0, "what": "sin and cos of 2*pi*phase, phase = (t mod 0.8 s) / 0.8 s"}]
    doc = {"control": {"policy_rate_hz": 50, "leg_joints": list(LEG_JOINTS),
                       "kp": [100, 100, 100, 150, 40, 40] * 2, "kd": [2, 2, 2, 4, 2, 2] * 2,
                       "default_angles": [-0.1, 0.0, 0.0, 0.3, -0.2, 0.0] * 2, "action_scale": 0.25},
           "observation": {"size": 47, "layout": [{"what": "", **b} for b in layout]},
           "trained_command_ranges": {"vx": [-1.0, 1.0], "vy": [-1.0, 1.0], "yaw_rate": [-1.0, 1.0]}}
    (folder / "policy.json").write_text(json.dumps(doc))
    rng = np.random.default_rng(0)
    np.savez(folder / "policy.npz", **{k: 0.1 * rng.standard_normal(shape) for k, shape in TENSOR_SHAPES.items()})
    return folder


@pytest.fixture(params=["synthetic"] + (["unitree"] if UNITREE_AVAILABLE else []))
def policy_dir(request, tmp_path) -> Path:
    return synthetic_policy(tmp_path / "policy") if request.param == "synthetic" else POLICY_DIR


def test_facts_match_the_model(policy_dir):
    p = G1Policy(policy_dir)
    f = p.facts
    assert f.leg_joints == LEG_JOINTS
    assert f.rate_hz == 50 and f.action_scale == 0.25
    np.testing.assert_array_equal(f.kp, [100, 100, 100, 150, 40, 40] * 2)
    np.testing.assert_array_equal(f.default_angles[:6], [-0.1, 0.0, 0.0, 0.3, -0.2, 0.0])


def test_numpy_network_matches_torch_lstm(policy_dir):
    import torch

    p = G1Policy(policy_dir)
    with np.load(policy_dir / "policy.npz") as z:
        w = {k: torch.tensor(z[k]) for k in z.files}
    lstm = torch.nn.LSTM(47, 64, 1)
    head = torch.nn.Sequential(torch.nn.Linear(64, 32), torch.nn.ELU(), torch.nn.Linear(32, 12))
    with torch.no_grad():
        for name in ("weight_ih_l0", "weight_hh_l0", "bias_ih_l0", "bias_hh_l0"):
            getattr(lstm, name).copy_(w[f"memory.{name}"])
        head[0].weight.copy_(w["actor.0.weight"])
        head[0].bias.copy_(w["actor.0.bias"])
        head[2].weight.copy_(w["actor.2.weight"])
        head[2].bias.copy_(w["actor.2.bias"])
        rng = np.random.default_rng(0)
        state = None
        p.reset()
        worst = 0.0
        for _ in range(50):
            obs = rng.normal(size=47)
            out, state = lstm(torch.tensor(obs, dtype=torch.float32).view(1, 1, 47), state)
            ref = head(out.view(64)).numpy()
            worst = max(worst, float(np.abs(p.act(obs) - ref).max()))
    assert worst < 1e-4  # float32 torch vs float64 numpy


def test_observation_layout():
    class Facts:
        default_angles = np.full(12, 0.1)
        gait_period = 0.8
        obs_scales = {"ang_vel": np.full(3, 0.25), "command": np.array([2.0, 2.0, 0.25]),  # noqa: RUF012 - read only
                      "joint_pos": np.ones(12), "joint_vel": np.full(12, 0.05)}

    obs = observation(Facts(), np.array([1.0, 2.0, 3.0]), np.array([1.0, 0, 0, 0]), np.array([0.5, -0.2, 0.4]),
                      np.full(12, 0.3), np.full(12, 2.0), np.arange(12.0), 0.2)
    assert obs.shape == (47,)
    np.testing.assert_allclose(obs[0:3], [0.25, 0.5, 0.75])
    np.testing.assert_allclose(obs[3:6], [0, 0, -1])  # upright: gravity straight down in the pelvis frame
    np.testing.assert_allclose(obs[6:9], [1.0, -0.4, 0.1])
    np.testing.assert_allclose(obs[9:21], 0.2)
    np.testing.assert_allclose(obs[21:33], 0.1)
    np.testing.assert_allclose(obs[33:45], np.arange(12.0))
    np.testing.assert_allclose(obs[45:47], [1.0, 0.0], atol=1e-12)  # t = 0.2 s: a quarter of the 0.8 s cycle


def test_missing_policy_says_where_to_get_it(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_VAR, str(tmp_path / "nowhere"))
    with pytest.raises(G1PolicyMissing, match=f"policy.npz is missing.*unitree_rl_gym.*{ENV_VAR}="):
        G1Policy()


def test_corrupt_policy_files_are_refused(tmp_path, policy_dir):
    d = tmp_path / "pol"
    shutil.copytree(policy_dir, d)
    (d / "policy.json").write_text("{ not json")
    with pytest.raises(G1PolicyMissing, match="corrupt JSON"):
        G1Policy(d)
    shutil.copy(policy_dir / "policy.json", d / "policy.json")
    with np.load(policy_dir / "policy.npz") as z:
        tensors = {k: z[k] for k in z.files}
    tensors["actor.2.weight"] = tensors["actor.2.weight"][:6]
    np.savez(d / "policy.npz", **tensors)
    with pytest.raises(G1PolicyMissing, match=r"actor.2.weight should be \(12, 32\)"):
        G1Policy(d)
    doc = json.loads((policy_dir / "policy.json").read_text())
    doc["observation"]["size"] = 48
    (d / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(G1PolicyMissing, match="47-value observation"):
        G1Policy(d)


def test_the_unitree_controller_builds_and_steps(policy_dir):
    """G1 on its optional controller: built from a policy folder, stepped without NaN, its own capability
    table (the policy's trained ranges, no head.height)."""
    import embodiments

    robot = embodiments.make("g1", controller="unitree", policy_dir=policy_dir)
    assert robot.controller_name == "unitree"
    assert not robot.capabilities().channel("head.height").supported
    robot.reset(0)
    for _ in range(10):
        robot.apply({"axes": {"walk.vx": 0.3}, "mode": "walk"})
        obs = robot.step()
    assert np.isfinite(obs.root_pose).all() and np.isfinite(obs.joint_pos).all()
    robot.close()


def test_the_controller_is_chosen_by_name_never_by_files(monkeypatch):
    from embodiments.g1.adapter import CONTROLLER_ENV, controller_choice
    from interface import UnknownNameError

    monkeypatch.delenv(CONTROLLER_ENV, raising=False)
    assert controller_choice(None) == "walker"
    monkeypatch.setenv(CONTROLLER_ENV, "unitree")
    assert controller_choice(None) == "unitree" and controller_choice("walker") == "walker"
    with pytest.raises(UnknownNameError, match="unknown G1 controller 'unitre'"):
        controller_choice("unitre")
