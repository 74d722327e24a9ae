"""What a robot can do with the operator interface: the physical meaning of each channel on it.

Every embodiment declares all 10 channels, supported or not, so that nothing a model asks for is dropped
silently: an unsupported channel is listed with the reason, and :class:`AppliedCommand` reports a
non-neutral value sent to it.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from interface import CATALOG, CHANNEL_NAMES, UnknownNameError, channel


@dataclass(frozen=True)
class ChannelMap:
    """The physical range one interface channel drives on a robot.

    For a stick channel, normalized -1 maps to ``at_low``, 0 to 0 and +1 to ``at_high`` (piecewise linear,
    so asymmetric ranges such as 0.3 m/s backward and 0.5 m/s forward keep neutral at rest). For a trigger
    channel, 0 maps to ``at_low`` and 1 to ``at_high``.

    Attributes:
        channel: interface channel name.
        supported: False where the robot has nothing to drive with it.
        at_low, at_high: physical values at the ends of the normalized range (``unit``).
        unit: m/s, rad/s, rad, m, or 1.
        drives: what it moves on this body (e.g. ``"neck joint head_yaw"``).
        note: caveats, or why it is unsupported.
        energy_gain: the positive end grows with gait.energy to ``at_high * (1 + energy_gain * energy)``
            (the interface's "more energy, faster": a stick channel's top speed at full energy).
    """

    channel: str
    supported: bool
    at_low: float = 0.0
    at_high: float = 0.0
    unit: str = ""
    drives: str = ""
    note: str = ""
    energy_gain: float = 0.0

    def __post_init__(self) -> None:
        channel(self.channel, "ChannelMap")
        if self.energy_gain and channel(self.channel).kind == "trigger":
            raise ValueError(f"ChannelMap {self.channel}: energy_gain applies to stick channels only")

    def high(self, energy: float = 0.0) -> float:
        """The physical value at normalized +1 at gait energy ``energy`` (0..1)."""
        return self.at_high * (1.0 + self.energy_gain * float(np.clip(energy, 0.0, 1.0)))

    def to_physical(self, value: float, energy: float = 0.0) -> float:
        """Physical target of a normalized value at gait energy ``energy`` (0 for an unsupported channel)."""
        if not self.supported:
            return 0.0
        c = channel(self.channel)
        if c.kind == "trigger":
            return self.at_low + value * (self.at_high - self.at_low)
        return value * self.high(energy) if value >= 0 else -value * self.at_low

    def to_normalized(self, physical: float, energy: float = 0.0) -> float:
        """Inverse of :meth:`to_physical` (clipped to the channel's range)."""
        if not self.supported:
            return 0.0
        c = channel(self.channel)
        high = self.high(energy)
        if c.kind == "trigger":
            span = self.at_high - self.at_low
            v = (physical - self.at_low) / span if span else 0.0
        elif physical >= 0:
            v = physical / high if high else 0.0
        else:
            v = -physical / self.at_low if self.at_low else 0.0
        return float(np.clip(v, c.low, c.high))


def unsupported(name: str, note: str) -> ChannelMap:
    """Shorthand for a channel the robot does not support."""
    return ChannelMap(name, False, note=note)


@dataclass(frozen=True)
class Capabilities:
    """Everything a robot declares about itself against the interface schema.

    Attributes:
        name: registry name.
        description: one line for people.
        channels: one :class:`ChannelMap` per interface channel, in interface order.
        behaviors: behavior names it plays.
        unsupported_behaviors: behavior name -> why not (every catalog entry is in one of the two).
        head: how the head channels map onto its body.
        control_hz: rate of ``step()`` (the interface's 50 Hz).
        physics_hz: MuJoCo physics rate.
        mass: kg. height: m (standing, head top).
    """

    name: str
    description: str
    channels: tuple[ChannelMap, ...]
    behaviors: tuple[str, ...]
    unsupported_behaviors: Mapping[str, str] = field(default_factory=dict)
    head: str = ""
    control_hz: int = 50
    physics_hz: int = 500
    mass: float = 0.0
    height: float = 0.0

    def __post_init__(self) -> None:
        names = tuple(c.channel for c in self.channels)
        if names != CHANNEL_NAMES:
            raise ValueError(f"{self.name}: capabilities must map every channel in interface order "
                             f"{CHANNEL_NAMES}, got {names}")
        catalog = {b.name for b in CATALOG}
        for b in (*self.behaviors, *self.unsupported_behaviors):
            if b not in catalog:
                raise UnknownNameError("behavior", b, sorted(catalog), f"capabilities of {self.name}")
        missing = catalog - set(self.behaviors) - set(self.unsupported_behaviors)
        if missing:
            raise ValueError(f"{self.name}: declare every catalog behavior as played or unsupported; "
                             f"missing {sorted(missing)}")

    def channel(self, name: str) -> ChannelMap:
        channel(name, f"capabilities of {self.name}")
        return self.channels[CHANNEL_NAMES.index(name)]

    def to_physical(self, axes: np.ndarray) -> dict[str, float]:
        """Physical targets of a normalized command vector, keyed by channel name (stick channels with an
        ``energy_gain`` scale with the vector's own gait.energy)."""
        energy = float(axes[CHANNEL_NAMES.index("gait.energy")])
        return {c.channel: c.to_physical(float(v), energy) for c, v in zip(self.channels, axes)}

    @property
    def supported_channels(self) -> tuple[str, ...]:
        return tuple(c.channel for c in self.channels if c.supported)

    def unsupported_report(self) -> list[str]:
        """Human-readable lines: each channel and behavior this robot does not do, and why."""
        lines = [f"channel {c.channel}: {c.note or 'unsupported'}" for c in self.channels if not c.supported]
        lines += [f"behavior {b}: {why}" for b, why in self.unsupported_behaviors.items()]
        return lines

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "channels": [
                {"channel": c.channel, "supported": c.supported, "at_low": c.at_low, "at_high": c.at_high,
                 "unit": c.unit, "drives": c.drives, "note": c.note,
                 "energy_gain": c.energy_gain}
                for c in self.channels
            ],
            "behaviors": list(self.behaviors),
            "unsupported_behaviors": dict(self.unsupported_behaviors),
            "head": self.head,
            "control_hz": self.control_hz,
            "physics_hz": self.physics_hz,
            "mass": self.mass,
            "height": self.height,
        }


def catalog_split(clips: Mapping[str, object], unsupported: Mapping[str, str]) -> tuple[tuple[str, ...], dict[str, str]]:
    """The catalog's behaviors a robot plays (those it has a clip for) and the others with their reason
    (``unsupported``, else ``"no clip"``)."""
    plays = tuple(b.name for b in CATALOG if b.name in clips)
    rest = {b.name: unsupported.get(b.name, "no clip") for b in CATALOG if b.name not in clips}
    return plays, rest
