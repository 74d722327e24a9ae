"""The ``g1`` embodiment: the Unitree G1 humanoid (example-robot-data) behind the operator interface.

Two controllers drive its legs:

* ``walker`` (the default, needs no files): the generic walker (:mod:`embodiments.walker`) configured by
  :func:`embodiments.g1.walker.g1_walker_config`: ZMP preview walking, Pinocchio kinematics, mink IK.
* ``unitree``: Unitree's released walking policy (:mod:`embodiments.g1.policy`), when its files are
  configured (``AUTOOP_G1_POLICY``).

The controller is chosen by the ``controller`` argument, else the environment variable
``AUTOOP_G1_CONTROLLER``, else ``walker``; never by which files happen to exist, so a result does not change
with the machine (docs/embodiments.md, "G1's two controllers").
"""

from __future__ import annotations

import os
from pathlib import Path

import mujoco

from embodiments.capabilities import Capabilities, ChannelMap, catalog_split, unsupported
from embodiments.g1.clips import CLIPS, UNSUPPORTED
from embodiments.g1.controller import G1Controller, G1ControllerConfig
from embodiments.g1.model import G1Gains, build_g1
from embodiments.g1.policy import G1Policy
from embodiments.g1.walker import g1_walker_config
from embodiments.motion import MotionController
from embodiments.registry import register
from embodiments.scene import SceneConfig
from embodiments.task_space import TASK_CLIPS
from embodiments.walker import WalkerConfig
from embodiments.walker.embodiment import WalkerEmbodiment, WalkRanges, walker_capabilities
from interface import SafetyConfig, UnknownNameError

CONTROLLER_ENV = "AUTOOP_G1_CONTROLLER"
CONTROLLERS = ("walker", "unitree")

_C = G1ControllerConfig()
#: The walker config (one instance: the capability table and the class share it).
CONFIG = g1_walker_config()
# the walker plays the task-space behaviors (stepping ones included) over G1's joint-space clips; the policy
# plays the joint-space clips alone
_WALKER_BEHAVIORS, _WALKER_UNSUPPORTED = catalog_split({**CLIPS, **TASK_CLIPS}, {})
_POLICY_BEHAVIORS, _POLICY_UNSUPPORTED = catalog_split(CLIPS, UNSUPPORTED)

#: G1 on the generic walker: the walking ranges are what it delivers (docs/embodiments.md, "G1's two controllers").
WALKER_CAPABILITIES = walker_capabilities(
    "g1", "Unitree G1 (29 DoF, example-robot-data) on the generic walker (ZMP preview, Pinocchio, mink IK)",
    CONFIG, WalkRanges(vx=(-0.3, 0.5), vy=(-0.2, 0.2), yaw_rate=(-0.8, 0.8)), _WALKER_BEHAVIORS,
    _WALKER_UNSUPPORTED, mass=33.3, height=1.32,
    head="no neck: head.yaw/pitch/roll turn the waist; stand mode stands still on both feet")

#: G1 on Unitree's policy: the ranges are the policy's trained command ranges.
UNITREE_CAPABILITIES = Capabilities(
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
    behaviors=_POLICY_BEHAVIORS,
    unsupported_behaviors=_POLICY_UNSUPPORTED,
    head="no neck: head.yaw/pitch/roll turn the waist (yaw +-0.5, pitch -0.15..0.3, roll +-0.15 rad); "
         "stand mode marches in place (the policy's zero command)",
    control_hz=50,
    physics_hz=500,
    mass=33.3,
    height=1.32,
)
CAPABILITIES = WALKER_CAPABILITIES


def controller_choice(controller: str | None) -> str:
    """The controller asked for: the argument, else ``AUTOOP_G1_CONTROLLER``, else ``walker``."""
    name = controller if controller is not None else os.environ.get(CONTROLLER_ENV, "walker")
    if name not in CONTROLLERS:
        raise UnknownNameError("G1 controller", name, list(CONTROLLERS))
    return name


@register
class G1(WalkerEmbodiment):
    """Unitree G1 in MuJoCo (see the module docstring and ``docs/adding-a-robot.md``)."""

    name = "g1"
    head_body = "torso_link"
    config = CONFIG
    clips = CLIPS

    def __init__(self, scene: SceneConfig | None = None, safety: SafetyConfig | None = None, assist: bool = False,
                 controller: str | None = None, walker: WalkerConfig | None = None,
                 policy_dir: str | Path | None = None, gains: G1Gains = G1Gains(),
                 policy_controller: G1ControllerConfig = G1ControllerConfig()) -> None:
        self.controller_name = controller_choice(controller)
        self.policy = G1Policy(policy_dir) if self.controller_name == "unitree" else None  # raises G1PolicyMissing
        self.gains = gains
        self.policy_controller_config = policy_controller
        super().__init__(scene, safety, assist, walker)

    def build_spec(self) -> mujoco.MjSpec:
        if self.policy is not None:
            return build_g1(self.gains)
        return super().build_spec()

    def make_controller(self, model: mujoco.MjModel) -> MotionController:
        if self.policy is not None:
            return G1Controller(model, self.policy, self.policy_controller_config)
        return super().make_controller(model)

    def capabilities(self) -> Capabilities:
        # `autoop embodiment list` asks an unbuilt instance: then the controller the settings choose
        name = getattr(self, "controller_name", None) or controller_choice(None)
        return UNITREE_CAPABILITIES if name == "unitree" else WALKER_CAPABILITIES
