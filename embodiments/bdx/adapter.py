"""The ``bdx`` embodiment: our BDX-like biped behind the operator interface."""

from __future__ import annotations

from collections.abc import Mapping

import mujoco

from embodiments.bdx.clips import CLIPS
from embodiments.bdx.controller import BipedController, ControllerConfig
from embodiments.bdx.model import BipedGains, build_biped
from embodiments.capabilities import Capabilities, ChannelMap, catalog_split
from embodiments.mujoco_adapter import MujocoEmbodiment
from embodiments.registry import register
from embodiments.scene import SceneConfig
from embodiments.task_space import TASK_CLIPS
from interface import SafetyConfig

_BEHAVIORS, _UNSUPPORTED_BEHAVIORS = catalog_split({**CLIPS, **TASK_CLIPS}, {})

CAPABILITIES = Capabilities(
    name="bdx",
    description="BDX-like biped, 0.66 m, 14.8 kg, 6-DoF legs (ankle roll added), 4-DoF neck; ZMP preview walking",
    channels=(
        ChannelMap("walk.vx", True, -0.3, 0.5, "m/s", "forward speed of the root (footsteps)",
                   note="forward up to 0.55 m/s at full gait.energy (longer, quicker steps)",
                   energy_gain=0.1),
        ChannelMap("walk.vy", True, -0.15, 0.15, "m/s", "sideways speed (leading-foot side steps)"),
        ChannelMap("walk.yaw_rate", True, -0.7, 0.7, "rad/s", "turning rate (footstep yaw)"),
        ChannelMap("head.pitch", True, -0.5, 0.6, "rad", "neck_pitch + head_pitch (total head pitch on the torso)"),
        ChannelMap("head.yaw", True, -1.0, 1.0, "rad", "head_yaw joint"),
        ChannelMap("head.roll", True, -0.4, 0.4, "rad", "head_roll joint"),
        ChannelMap("head.height", True, -0.06, 0.01, "m", "pelvis height through the legs in stand mode; "
                   "neck lean in walk mode", note="in walk mode the neck reaches about -0.04..+0.01 m; up to "
                   "+0.01 m only: higher, a leg rolled by torso.roll runs out of reach (docs/bdx.md)"),
        ChannelMap("torso.pitch", True, -0.25, 0.25, "rad", "pelvis pitch through the legs (stand mode)"),
        ChannelMap("torso.roll", True, -0.12, 0.12, "rad", "pelvis roll through the legs (stand mode)"),
        ChannelMap("gait.energy", True, 0.0, 1.0, "1", "step period 0.36 -> 0.33 s (shortest 0.33 -> 0.32 s), "
                   "longest straight step 0.15 -> 0.17 m, swing height 5 -> 5.5 cm"),
    ),
    behaviors=_BEHAVIORS,
    unsupported_behaviors=_UNSUPPORTED_BEHAVIORS,
    head="4-DoF neck: head.pitch on neck_pitch + head_pitch, head.yaw on head_yaw, head.roll on head_roll, "
         "head.height on the legs (stand) or the neck lean (walk)",
    control_hz=50,
    physics_hz=500,
    mass=14.8,
    height=0.66,
)


class _Motion(BipedController):
    """The biped controller under the :class:`~embodiments.motion.MotionController` protocol."""

    def command(self, mode: str, physical: Mapping[str, float]) -> None:  # type: ignore[override]
        self.command_from(mode, physical)


@register
class Bdx(MujocoEmbodiment):
    """BDX-like biped in MuJoCo (see ``docs/bdx.md``)."""

    name = "bdx"
    root_body = "torso"
    head_body = "head"
    foot_bodies = ("left_foot", "right_foot")

    def __init__(self, scene: SceneConfig | None = None, safety: SafetyConfig | None = None, assist: bool = False,
                 gains: BipedGains = BipedGains(), controller: ControllerConfig = ControllerConfig()) -> None:
        self.gains = gains
        self.controller_config = controller
        super().__init__(scene, safety, assist)

    def build_spec(self) -> mujoco.MjSpec:
        return build_biped(self.gains)

    def make_controller(self, model: mujoco.MjModel) -> _Motion:
        return _Motion(model, self.controller_config)

    def capabilities(self) -> Capabilities:
        return CAPABILITIES
