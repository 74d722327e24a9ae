"""The 10 continuous channels of the operator interface (schema version 1).

Values are normalized like a gamepad: stick channels lie in [-1, 1] with neutral 0, trigger channels in
[0, 1] with neutral 0. Each embodiment maps a normalized value to a physical quantity of its own
(``unit`` says which kind: m/s, rad/s, rad, m, or 1 for a dimensionless level); the mapping lives in the
embodiment's capabilities, never here.

Sign conventions follow the robot-heading frame (x forward, y left, z up) and the right-hand rule:
``walk.vy > 0`` walks left, ``walk.yaw_rate > 0`` turns left (counter-clockwise seen from above),
``head.yaw > 0`` looks left, ``head.pitch > 0`` and ``torso.pitch > 0`` tip forward/down, ``head.roll > 0``
and ``torso.roll > 0`` tilt toward the robot's right, ``head.height > 0`` raises the head.

Gamepad conventions: a stick pushed up or right reads positive; a channel whose sign is opposite to
its control is marked ``inverted`` in its binding. A binding with a ``modifier`` acts only while that
button is held. A channel with no binding in a mode is not driven in that mode: the motion controller
eases it back to neutral.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

from interface.errors import UnknownNameError
from interface.modes import MODES

ChannelKind = Literal["stick", "trigger"]

#: Analog controls of a standard gamepad.
AXES_CONTROLS: tuple[str, ...] = (
    "left_stick_x",
    "left_stick_y",
    "right_stick_x",
    "right_stick_y",
    "left_trigger",
    "right_trigger",
)

#: Buttons of a standard gamepad.
BUTTONS: tuple[str, ...] = (
    "A", "B", "X", "Y",
    "dpad_up", "dpad_down", "dpad_left", "dpad_right",
    "LB", "RB", "start", "back", "L3", "R3",
)

#: The button that toggles walk/stand.
MODE_TOGGLE_BUTTON: str = "RB"
#: The button that, held, switches the sticks to their second layer (see bindings).
MODIFIER_BUTTON: str = "LB"


@dataclass(frozen=True)
class Binding:
    """Where a channel sits on a standard gamepad in one mode."""

    control: str
    modifier: str | None = None
    inverted: bool = False

    def __post_init__(self) -> None:
        if self.control not in AXES_CONTROLS:
            raise UnknownNameError("gamepad control", self.control, AXES_CONTROLS)
        if self.modifier is not None and self.modifier not in BUTTONS:
            raise UnknownNameError("gamepad button", self.modifier, BUTTONS)

    def describe(self) -> str:
        text = f"{self.modifier} + {self.control}" if self.modifier else self.control
        return text + " (inverted)" if self.inverted else text


@dataclass(frozen=True)
class Channel:
    """One continuous operator channel.

    Attributes:
        name: dotted name, ``group.quantity``.
        kind: ``stick`` ([-1, 1]) or ``trigger`` ([0, 1]).
        neutral: value with the control released.
        unit: kind of physical quantity an embodiment maps it to (m/s, rad/s, rad, m, 1).
        meaning: what the channel does, with its sign convention.
        bindings: mode name -> :class:`Binding`, or None where the channel is not driven in that mode.
        slew_rate: default safety slew limit, normalized units per second.
    """

    name: str
    kind: ChannelKind
    neutral: float
    unit: str
    meaning: str
    bindings: Mapping[str, Binding | None] = field(default_factory=dict)
    slew_rate: float = 5.0

    @property
    def low(self) -> float:
        return -1.0 if self.kind == "stick" else 0.0

    @property
    def high(self) -> float:
        return 1.0

    def __post_init__(self) -> None:
        if set(self.bindings) != set(MODES):
            raise ValueError(f"channel {self.name}: bindings must name every mode {MODES}, got {sorted(self.bindings)}")
        if not self.low <= self.neutral <= self.high:
            raise ValueError(f"channel {self.name}: neutral {self.neutral} outside [{self.low}, {self.high}]")
        if self.kind == "trigger" and any(b is not None and "trigger" not in b.control for b in self.bindings.values()):
            raise ValueError(f"channel {self.name}: a trigger channel must be bound to a trigger")


def _b(control: str, modifier: str | None = None, inverted: bool = False) -> Binding:
    return Binding(control, modifier, inverted)


CHANNELS: tuple[Channel, ...] = (
    Channel("walk.vx", "stick", 0.0, "m/s", "forward (+) / backward (-) walking speed in the robot-heading frame",
            {"walk": _b("left_stick_y"), "stand": None}, slew_rate=4.0),
    Channel("walk.vy", "stick", 0.0, "m/s", "sideways walking speed, + to the robot's left",
            {"walk": _b("left_stick_x", inverted=True), "stand": None}, slew_rate=4.0),
    Channel("walk.yaw_rate", "stick", 0.0, "rad/s", "turning rate, + counter-clockwise seen from above (turn left)",
            {"walk": _b("right_stick_x", inverted=True), "stand": None}, slew_rate=5.0),
    Channel("head.pitch", "stick", 0.0, "rad", "head pitch relative to the torso, + looks down",
            {"walk": _b("right_stick_y", inverted=True), "stand": _b("right_stick_y", inverted=True)}, slew_rate=6.0),
    Channel("head.yaw", "stick", 0.0, "rad", "head yaw relative to the torso, + looks left",
            {"walk": _b("right_stick_x", "LB", inverted=True), "stand": _b("right_stick_x", inverted=True)},
            slew_rate=6.0),
    Channel("head.roll", "stick", 0.0, "rad", "head roll relative to the torso, + tilts toward the robot's right",
            {"walk": _b("left_stick_x", "LB"), "stand": _b("right_stick_x", "LB")}, slew_rate=6.0),
    Channel("head.height", "stick", 0.0, "m", "head height offset from the nominal posture, + raises",
            {"walk": _b("left_stick_y", "LB"), "stand": _b("right_stick_y", "LB")}, slew_rate=3.0),
    Channel("torso.pitch", "stick", 0.0, "rad", "torso lean in stand mode, + leans forward",
            {"walk": None, "stand": _b("left_stick_y")}, slew_rate=3.0),
    Channel("torso.roll", "stick", 0.0, "rad", "torso lean in stand mode, + leans to the robot's right",
            {"walk": None, "stand": _b("left_stick_x")}, slew_rate=3.0),
    Channel("gait.energy", "trigger", 0.0, "1", "gait energy: 0 calm, 1 energetic (faster, higher step frequency)",
            {"walk": _b("right_trigger"), "stand": None}, slew_rate=4.0),
)

#: Channel names in vector order: ``axes[i]`` is the value of ``CHANNEL_NAMES[i]``.
CHANNEL_NAMES: tuple[str, ...] = tuple(c.name for c in CHANNELS)
#: Number of continuous channels.
NUM_CHANNELS: int = len(CHANNELS)

_BY_NAME: dict[str, Channel] = {c.name: c for c in CHANNELS}


def channel(name: str, where: str | None = None) -> Channel:
    """The channel called ``name``; raises :class:`UnknownNameError` listing the known names."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise UnknownNameError("channel", name, CHANNEL_NAMES, where) from None


def channel_index(name: str, where: str | None = None) -> int:
    """Position of channel ``name`` in the command vector."""
    channel(name, where)
    return CHANNEL_NAMES.index(name)


def _check_bindings_unique() -> None:
    """Two channels must never share a control (with the same modifier) in one mode."""
    for mode in MODES:
        seen: dict[tuple[str, str | None], str] = {}
        for c in CHANNELS:
            b = c.bindings[mode]
            if b is None:
                continue
            key = (b.control, b.modifier)
            if key in seen:
                raise AssertionError(f"mode {mode}: {c.name} and {seen[key]} share {b.describe()}")
            seen[key] = c.name


_check_bindings_unique()
assert NUM_CHANNELS == 10, "schema version 1 has exactly 10 continuous channels"
