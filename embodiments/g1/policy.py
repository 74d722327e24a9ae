"""Unitree's released G1 walking policy, run with NumPy: a one-layer LSTM (47 -> 64) and a two-layer head
with an ELU (64 -> 32 -> 12), and the 47-value observation it was trained on.

The weights and facts are data, not part of this repository (BSD-3-Clause, Unitree Robotics; the licence
travels with them). Where to find them: the ``policy_dir`` argument, else the environment variable
``AUTOOP_G1_POLICY``, else a ``shared/g1_locomotion`` folder beside this checkout.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from embodiments.contract import EmbodimentUnavailable

ENV_VAR = "AUTOOP_G1_POLICY"
WHERE_TO_GET = (
    "Unitree's G1 walking policy (unitreerobotics/unitree_rl_gym, deploy/pre_train/g1/motion.pt, BSD-3-Clause) "
    "is needed as plain weights: a folder with policy.npz (the module's tensors) and policy.json (its facts). "
    f"Set {ENV_VAR}=/path/to/that/folder."
)


#: The tensors of ``policy.npz`` and their shapes: the LSTM (47 -> 64) and the head (64 -> 32 -> 12).
TENSOR_SHAPES = {"memory.weight_ih_l0": (256, 47), "memory.weight_hh_l0": (256, 64), "memory.bias_ih_l0": (256,),
                 "memory.bias_hh_l0": (256,), "actor.0.weight": (32, 64), "actor.0.bias": (32,),
                 "actor.2.weight": (12, 32), "actor.2.bias": (12,)}


class G1PolicyMissing(EmbodimentUnavailable):
    """The policy's weights or facts file is not where the settings point."""


def default_policy_dir() -> Path | None:
    """The folder the settings point to, or None when nothing is set or found."""
    env = os.environ.get(ENV_VAR)
    if env:
        return Path(env)
    here = Path(__file__).resolve()
    for base in (here.parents[2], Path.cwd()):
        candidate = base.parent / "shared" / "g1_locomotion"
        if (candidate / "policy.npz").is_file():
            return candidate
    return None


@dataclass(frozen=True)
class PolicyFacts:
    """What ``policy.json`` says, checked on load."""

    leg_joints: tuple[str, ...]
    kp: np.ndarray
    kd: np.ndarray
    default_angles: np.ndarray
    action_scale: float
    rate_hz: float
    obs_scales: dict[str, np.ndarray]
    gait_period: float
    command_ranges: dict[str, tuple[float, float]]


def _facts(doc: dict, path: Path) -> PolicyFacts:
    try:
        ctrl = doc["control"]
        layout = doc["observation"]["layout"]
        if doc["observation"]["size"] != 47 or len(layout) != 7:
            raise ValueError("expected the 47-value observation in 7 blocks")
        scales = {
            "ang_vel": np.full(3, float(layout[0]["scale"])),
            "command": np.asarray(layout[2]["scale"], dtype=np.float64),
            "joint_pos": np.full(12, float(layout[3]["scale"])),
            "joint_vel": np.full(12, float(layout[4]["scale"])),
        }
        period = 0.8
        if "0.8 s" not in layout[6]["what"]:
            raise ValueError(f"unexpected phase description {layout[6]['what']!r}")
        ranges = {k: (float(v[0]), float(v[1])) for k, v in doc["trained_command_ranges"].items()}
        return PolicyFacts(tuple(ctrl["leg_joints"]), np.asarray(ctrl["kp"], float), np.asarray(ctrl["kd"], float),
                           np.asarray(ctrl["default_angles"], float), float(ctrl["action_scale"]),
                           float(ctrl["policy_rate_hz"]), scales, period, ranges)
    except (KeyError, IndexError, TypeError, ValueError) as e:
        raise G1PolicyMissing(f"{path}: not the G1 policy facts this adapter knows ({e}). {WHERE_TO_GET}") from None


class G1Policy:
    """The policy network with its recurrent state; :meth:`reset` zeroes it, :meth:`act` runs one step."""

    def __init__(self, policy_dir: str | Path | None = None) -> None:
        folder = Path(policy_dir) if policy_dir is not None else default_policy_dir()
        if folder is None:
            raise G1PolicyMissing(f"no G1 policy configured. {WHERE_TO_GET}")
        weights, facts = folder / "policy.npz", folder / "policy.json"
        for f in (weights, facts):
            if not f.is_file():
                raise G1PolicyMissing(f"{f} is missing. {WHERE_TO_GET}")
        try:
            doc = json.loads(facts.read_text(encoding="utf-8"))
        except json.JSONDecodeError as e:
            raise G1PolicyMissing(f"{facts}: corrupt JSON ({e}). {WHERE_TO_GET}") from None
        self.facts = _facts(doc, facts)
        try:
            with np.load(weights, allow_pickle=False) as z:
                w = {k: z[k].astype(np.float64) for k in z.files}
        except (OSError, ValueError) as e:
            raise G1PolicyMissing(f"{weights}: unreadable ({e}). {WHERE_TO_GET}") from None
        for k, shape in TENSOR_SHAPES.items():
            if k not in w or w[k].shape != shape:
                raise G1PolicyMissing(f"{weights}: tensor {k} should be {shape}, got "
                                      f"{w[k].shape if k in w else 'nothing'}. {WHERE_TO_GET}")
        self._w_ih, self._w_hh = w["memory.weight_ih_l0"], w["memory.weight_hh_l0"]
        self._b = w["memory.bias_ih_l0"] + w["memory.bias_hh_l0"]
        self._a0w, self._a0b = w["actor.0.weight"], w["actor.0.bias"]
        self._a2w, self._a2b = w["actor.2.weight"], w["actor.2.bias"]
        self.folder = folder
        self.reset()

    def reset(self) -> None:
        self.h = np.zeros(64)
        self.c = np.zeros(64)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """One 50 Hz step: observation (47,) -> raw action (12,)."""
        gates = self._w_ih @ obs + self._w_hh @ self.h + self._b
        i, f, g, o = np.split(gates, 4)  # PyTorch's gate order
        i, f, o = 1.0 / (1.0 + np.exp(-i)), 1.0 / (1.0 + np.exp(-f)), 1.0 / (1.0 + np.exp(-o))
        self.c = f * self.c + i * np.tanh(g)
        self.h = o * np.tanh(self.c)
        x = self._a0w @ self.h + self._a0b
        x = np.where(x > 0, x, np.expm1(np.minimum(x, 0.0)))  # ELU(alpha=1)
        return self._a2w @ x + self._a2b


def observation(facts: PolicyFacts, ang_vel_body: np.ndarray, quat_wxyz: np.ndarray, command: np.ndarray,
                q_legs: np.ndarray, dq_legs: np.ndarray, last_action: np.ndarray, t: float) -> np.ndarray:
    """The 47-value observation of ``policy.json`` (pelvis frame; command = vx, vy m/s and yaw rate rad/s)."""
    w, x, y, z = quat_wxyz
    gravity = np.array([2 * (w * y - z * x), -2 * (z * y + w * x), 1 - 2 * (w * w + z * z)])
    phase = (t % facts.gait_period) / facts.gait_period
    s = facts.obs_scales
    return np.concatenate([
        ang_vel_body * s["ang_vel"],
        gravity,
        command * s["command"],
        (q_legs - facts.default_angles) * s["joint_pos"],
        dq_legs * s["joint_vel"],
        last_action,
        [np.sin(2 * np.pi * phase), np.cos(2 * np.pi * phase)],
    ])
