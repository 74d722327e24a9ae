"""The ``g1`` embodiment: the Unitree G1 humanoid behind the operator interface."""

from __future__ import annotations

from pathlib import Path

import mujoco

from embodiments.capabilities import Capabilities, ChannelMap, unsupported
from embodiments.g1.clips import CLIPS, UNSUPPORTED
from embodiments.g1.controller import G1Controller, G1ControllerConfig
from embodiments.g1.model import G1Gains, build_g1
from embodiments.g1.policy import G1Policy
from embodiments.mujoco_adapter import MujocoEmbodiment
from embodiments.registry import register
from embodiments.scene import SceneConfig
from interface import CATALOG, SafetyConfig

_C = G1ControllerConfig()

CAPABILITIES = Capabilities(
    name="g1",
    description="Unitree G1 (29 DoF, example-robot-data), legs by Unitree's released walking policy",
    channels=(
        ChannelMap("walk.vx", True, -0.5, 0.8, "m/s", "policy velocity command vx"),
        ChannelMap("walk.vy", True, -0.3, 0.3, "m/s", "policy velocity command vy"),
        ChannelMap("walk.yaw_rate", True, -0.8, 0.8, "rad/s", "policy yaw-rate command"),
        ChannelMap("head.pitch", True, _C.waist_pitch[0], _C.waist_pitch[1], "rad", "waist_pitch_joint",
                   note="G1 has no neck: the waist pitches the whole upper body"),
        ChannelMap("head.yaw", True, -_C.waist_yaw, _C.waist_yaw, "rad", "waist_yaw_joint",
                   note="G1 has no neck: the waist turns the upper body"),
        ChannelMap("head.roll", True, -_C.waist_roll, _C.waist_roll, "rad", "waist_roll_joint"),
        unsupported("head.height", "G1 has no neck and its walking policy holds a fixed base height"),
        ChannelMap("torso.pitch", True, _C.waist_pitch[0], _C.waist_pitch[1], "rad",
                   "waist_pitch_joint in stand mode (added to head.pitch, clipped to the waist's range)"),
        ChannelMap("torso.roll", True, -_C.waist_roll, _C.waist_roll, "rad",
                   "waist_roll_joint in stand mode (added to head.roll, clipped)"),
        unsupported("gait.energy", "the walking policy has no gait-energy input"),
    ),
    behaviors=tuple(b.name for b in CATALOG if b.name in CLIPS),
    unsupported_behaviors={**{b.name: "no clip" for b in CATALOG if b.name not in CLIPS and b.name not in UNSUPPORTED},
                           **UNSUPPORTED},
    head="no neck: head.yaw/pitch/roll turn the waist (yaw +-0.5, pitch -0.15..0.3, roll +-0.15 rad); "
         "stand mode marches in place (the policy's zero command)",
    control_hz=50,
    physics_hz=500,
    mass=33.3,
    height=1.32,
)


@register
class G1(MujocoEmbodiment):
    """Unitree G1 in MuJoCo, walking with Unitree's policy (see ``docs/adding-a-robot.md``)."""

    name = "g1"
    root_body = "pelvis"
    head_body = "torso_link"
    foot_bodies = ("left_ankle_roll_link", "right_ankle_roll_link")

    def __init__(self, scene: SceneConfig | None = None, safety: SafetyConfig | None = None, assist: bool = False,
                 policy_dir: str | Path | None = None, gains: G1Gains = G1Gains(),
                 controller: G1ControllerConfig = G1ControllerConfig()) -> None:
        self.policy = G1Policy(policy_dir)  # raises G1PolicyMissing, saying where to get it
        self.gains = gains
        self.controller_config = controller
        super().__init__(scene, safety, assist)

    def build_spec(self) -> mujoco.MjSpec:
        return build_g1(self.gains)

    def make_controller(self, model: mujoco.MjModel) -> G1Controller:
        return G1Controller(model, self.policy, self.controller_config)

    def capabilities(self) -> Capabilities:
        return CAPABILITIES
