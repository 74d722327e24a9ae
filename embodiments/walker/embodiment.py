"""A robot on the generic walker, as an embodiment: its spec, controller and capabilities from its
:class:`~embodiments.walker.config.WalkerConfig`, its behavior clips and its declared walking ranges.

A subclass sets ``name``, ``head_body``, ``config`` and ``clips``, returns the table of
:func:`walker_capabilities` (its declared walking ranges, the behaviors it cannot play with reasons) from
``capabilities()`` and registers itself; that is all the code a configured robot has (``embodiments/talos/``).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import ClassVar

import mujoco

from embodiments.behavior_player import ClipPlayer
from embodiments.capabilities import Capabilities, ChannelMap, unsupported
from embodiments.mujoco_adapter import MujocoEmbodiment
from embodiments.robot_data import build_urdf_robot
from embodiments.scene import SceneConfig, add_track_camera
from embodiments.task_space import TASK_CLIPS
from embodiments.walker.config import WalkerConfig, WalkRanges
from embodiments.walker.controller import WalkerController, add_soles
from interface import CHANNEL_NAMES, SafetyConfig

#: Blend time (s) of behavior clips at both ends.
CLIP_BLEND = 0.25
_GAZE_CHANNELS = ("head.pitch", "head.yaw", "head.roll", "torso.pitch", "torso.roll")


def walker_capabilities(name: str, description: str, config: WalkerConfig, walk: WalkRanges,
                        behaviors: tuple[str, ...], unsupported_behaviors: Mapping[str, str], mass: float,
                        height: float, head: str) -> Capabilities:
    """Capabilities of a walker robot: the walk channels from ``walk``, the head and torso channels from its
    gaze joints (unsupported where it has none), head.height from its stand height range."""
    gaze = {g.channel: g for g in config.gaze}

    def head_channel(ch: str) -> ChannelMap:
        g = gaze.get(ch)
        if g is None:
            return unsupported(ch, f"no joint for {ch} in {name}'s walker config")
        extra = " in stand mode (added to the head channel's joint, clipped)" if ch.startswith("torso") else ""
        return ChannelMap(ch, True, g.limit[0], g.limit[1], "rad", f"{g.joint}{extra}")

    lo, hi = config.height_range
    height_channel = (ChannelMap("head.height", True, lo, hi, "m", "pelvis height in stand (knee bend)",
                                 note="stand mode only: the walker keeps its walking height while stepping")
                      if hi > lo else unsupported("head.height", f"no height range in {name}'s walker config"))
    channels = {
        "walk.vx": ChannelMap("walk.vx", True, *walk.vx, "m/s", "footstep planner forward velocity"),
        "walk.vy": ChannelMap("walk.vy", True, *walk.vy, "m/s", "footstep planner lateral velocity"),
        "walk.yaw_rate": ChannelMap("walk.yaw_rate", True, *walk.yaw_rate, "rad/s", "footstep planner yaw rate"),
        **{ch: head_channel(ch) for ch in _GAZE_CHANNELS},
        "head.height": height_channel,
        "gait.energy": ChannelMap("gait.energy", True, 0.0, 1.0, "1", "step period and swing height"),
    }
    return Capabilities(
        name=name, description=description, channels=tuple(channels[c] for c in CHANNEL_NAMES),
        behaviors=behaviors, unsupported_behaviors=dict(unsupported_behaviors), head=head, control_hz=50,
        physics_hz=500, mass=mass, height=height)


class WalkerEmbodiment(MujocoEmbodiment):
    """A URDF robot on the generic walker (see the module docstring)."""

    config: ClassVar[WalkerConfig]
    clips: ClassVar[Mapping[str, Callable[[float], dict[str, float]]]] = {}
    head_body: str = ""

    def __init__(self, scene: SceneConfig | None = None, safety: SafetyConfig | None = None, assist: bool = False,
                 walker: WalkerConfig | None = None) -> None:
        self.walker_config = walker or type(self).config
        self.root_body = self.walker_config.pelvis
        self.foot_bodies = tuple(s.body for s in self.walker_config.soles)
        super().__init__(scene, safety, assist)

    def build_spec(self) -> mujoco.MjSpec:
        spec = build_urdf_robot(self.walker_config.robot)
        spec.modelname = self.name
        add_soles(spec, self.walker_config)
        add_track_camera(spec, self.walker_config.pelvis, self.capabilities().height)
        return spec

    def make_controller(self, model: mujoco.MjModel) -> WalkerController:
        clips = all_clips(type(self).clips, self.walker_config)
        return WalkerController(model, self.walker_config, lambda: ClipPlayer(clips, CLIP_BLEND),
                                step_limits=declared_walk_ranges(self.capabilities()))


def declared_walk_ranges(caps: Capabilities) -> WalkRanges:
    """The walking ranges a capability table declares (the physical ends of walk.vx, walk.vy, walk.yaw_rate):
    what the walker clamps a behavior's stepping pattern to."""
    ends = {c.channel: (c.at_low, c.at_high) for c in caps.channels}
    return WalkRanges(ends["walk.vx"], ends["walk.vy"], ends["walk.yaw_rate"])


def all_clips(clips: Mapping[str, Callable], config: WalkerConfig) -> dict[str, Callable]:
    """A walker robot's behaviors: its joint-space clips, and the task-space behaviors
    (:data:`embodiments.task_space.TASK_CLIPS`) where it can play them (a ``gaze_body`` in its config); the
    task-space definition replaces a joint-space clip of the same name."""
    return {**clips, **(TASK_CLIPS if config.gaze_body else {})}
