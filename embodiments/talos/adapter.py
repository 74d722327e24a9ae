"""The ``talos`` embodiment: PAL Robotics' TALOS (example-robot-data, ``talos_reduced.urdf``) on the
generic walker. Everything robot-specific is its config, this capability table and its clips."""

from __future__ import annotations

from embodiments.capabilities import catalog_split
from embodiments.registry import register
from embodiments.talos.clips import CLIPS, UNSUPPORTED
from embodiments.talos.config import talos_walker_config
from embodiments.task_space import TASK_CLIPS
from embodiments.walker.embodiment import WalkerEmbodiment, WalkRanges, walker_capabilities

#: The walker config (one instance: the capability table and the class share it).
CONFIG = talos_walker_config()
_BEHAVIORS, _UNSUPPORTED_BEHAVIORS = catalog_split({**CLIPS, **TASK_CLIPS}, UNSUPPORTED)
CAPABILITIES = walker_capabilities(
    "talos", "PAL Robotics TALOS (32 DoF, example-robot-data) on the generic walker", CONFIG,
    WalkRanges(vx=(-0.2, 0.4), vy=(-0.15, 0.15), yaw_rate=(-0.4, 0.4)), _BEHAVIORS, _UNSUPPORTED_BEHAVIORS,
    mass=90.3, height=1.75, head="a real neck: head.yaw/pitch turn it (no neck roll: head.roll unsupported)")


@register
class Talos(WalkerEmbodiment):
    """TALOS in MuJoCo (see ``docs/adding-a-robot.md``)."""

    name = "talos"
    head_body = "head_2_link"
    config = CONFIG
    clips = CLIPS

    def capabilities(self):
        return CAPABILITIES
