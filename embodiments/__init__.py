"""Robot adapters: one per embodiment, each mapping operator-interface commands to a MuJoCo controller.

    import embodiments
    embodiments.names()              # ['bdx', ...]
    robot = embodiments.make("bdx")
    obs = robot.reset(seed=0)

The contract is in :mod:`embodiments.contract`; the generic MuJoCo pieces in
:mod:`embodiments.mujoco_adapter`; each robot in its own subpackage. Robots in other packages register
through the ``autoop.embodiments`` entry-point group (see :mod:`embodiments.registry`).
"""

from embodiments.capabilities import Capabilities, ChannelMap
from embodiments.contract import (
    AppliedCommand,
    Embodiment,
    EmbodimentUnavailable,
    EpisodeMetrics,
    Observation,
)
from embodiments.registry import REGISTRY, get, make, names, register

# Built-in robots register on import; they stay after the contract and the registry they use.
# isort: split
from embodiments.bdx.adapter import Bdx
from embodiments.g1.adapter import G1
from embodiments.talos.adapter import Talos

__all__ = [
    "G1", "REGISTRY", "AppliedCommand", "Bdx", "Capabilities", "ChannelMap", "Embodiment", "EmbodimentUnavailable",
    "EpisodeMetrics", "Observation", "Talos", "get", "make", "names", "register",
]
