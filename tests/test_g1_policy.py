"""Unitree's G1 walking policy in NumPy: checked against policy.json's facts and against PyTorch's LSTM."""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from embodiments.g1.model import LEG_JOINTS
from embodiments.g1.policy import ENV_VAR, G1Policy, G1PolicyMissing, default_policy_dir, observation

POLICY_DIR = default_policy_dir()
needs_policy = pytest.mark.skipif(
    POLICY_DIR is None or not (POLICY_DIR / "policy.npz").is_file(),
    reason=f"Unitree's G1 policy is not available (set {ENV_VAR}, see embodiments/g1/policy.py)",
)


@needs_policy
def test_facts_match_the_model():
    p = G1Policy(POLICY_DIR)
    f = p.facts
    assert f.leg_joints == LEG_JOINTS
    assert f.rate_hz == 50 and f.action_scale == 0.25
    np.testing.assert_array_equal(f.kp, [100, 100, 100, 150, 40, 40] * 2)
    np.testing.assert_array_equal(f.default_angles[:6], [-0.1, 0.0, 0.0, 0.3, -0.2, 0.0])


@needs_policy
def test_numpy_network_matches_torch_lstm():
    torch = pytest.importorskip("torch")
    p = G1Policy(POLICY_DIR)
    with np.load(POLICY_DIR / "policy.npz") as z:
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
        obs_scales = {"ang_vel": np.full(3, 0.25), "command": np.array([2.0, 2.0, 0.25]),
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


@needs_policy
def test_corrupt_policy_files_are_refused(tmp_path):
    d = tmp_path / "pol"
    shutil.copytree(POLICY_DIR, d)
    (d / "policy.json").write_text("{ not json")
    with pytest.raises(G1PolicyMissing, match="corrupt JSON"):
        G1Policy(d)
    shutil.copy(POLICY_DIR / "policy.json", d / "policy.json")
    with np.load(POLICY_DIR / "policy.npz") as z:
        tensors = {k: z[k] for k in z.files}
    tensors["actor.2.weight"] = tensors["actor.2.weight"][:6]
    np.savez(d / "policy.npz", **tensors)
    with pytest.raises(G1PolicyMissing, match=r"actor.2.weight should be \(12, 32\)"):
        G1Policy(d)
    doc = json.loads((POLICY_DIR / "policy.json").read_text())
    doc["observation"]["size"] = 48
    (d / "policy.json").write_text(json.dumps(doc))
    with pytest.raises(G1PolicyMissing, match="47-value observation"):
        G1Policy(d)
