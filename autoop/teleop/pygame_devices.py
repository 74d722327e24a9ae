"""A physical gamepad and the keyboard, read with pygame (the optional ``autoop[teleop]`` extra).

pygame is imported only when a device is opened, so nothing else in AutoOp needs it. The conversion from
raw readings to a :class:`~autoop.teleop.devices.GamepadState` is a pure function of the readings
(:func:`pad_state`, :func:`keyboard_state`), tested without pygame, a joystick or a display.

**Gamepad** (:class:`PygameGamepad`): pygame's joystick API, as LeRobot's gamepad teleoperator reads a pad.
A :class:`PadLayout` declares which raw axis, button and hat index is which standard control; the default
(``xbox``) is an Xbox-style pad under SDL2 on Linux/Windows. pygame reports a stick pushed *up* as negative,
so the y axes carry ``sign = -1``; triggers read -1 released .. 1 pulled and are mapped to [0, 1]. A small
radial dead zone keeps a resting stick at exactly 0.

**Keyboard** (:class:`KeyboardDevice`): keys held in a small pygame window (it needs a display); see
:data:`KEYMAP`. Closing the window or Escape ends the session as Ctrl-C does.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from autoop.teleop.devices import DeviceError, GamepadState, axis_range
from interface.channels import AXES_CONTROLS, BUTTONS
from interface.errors import UnknownNameError

#: Stick readings whose magnitude is below this read 0 (normalized units).
DEAD_ZONE: float = 0.08


@dataclass(frozen=True)
class AxisMap:
    """Raw axis ``index`` (pygame's numbering) with ``sign`` (+1/-1) for a stick; for a trigger, the raw
    -1..1 reading is mapped onto 0..1."""

    index: int
    sign: float = 1.0


@dataclass(frozen=True)
class PadLayout:
    """Which raw index is which standard control on one kind of pad.

    Attributes:
        name: layout name (:data:`LAYOUTS`).
        axes: control name -> :class:`AxisMap`.
        buttons: button name -> raw button index.
        dpad_hat: index of the hat that is the d-pad, or None if the d-pad reads as buttons.
    """

    name: str
    axes: Mapping[str, AxisMap]
    buttons: Mapping[str, int]
    dpad_hat: int | None = 0
    dead_zone: float = DEAD_ZONE

    def __post_init__(self) -> None:
        for c in self.axes:
            if c not in AXES_CONTROLS:
                raise UnknownNameError("gamepad control", c, AXES_CONTROLS, f"pad layout {self.name}")
        for b in self.buttons:
            if b not in BUTTONS:
                raise UnknownNameError("gamepad button", b, BUTTONS, f"pad layout {self.name}")


XBOX = PadLayout(
    "xbox",
    axes={"left_stick_x": AxisMap(0), "left_stick_y": AxisMap(1, -1.0), "left_trigger": AxisMap(2),
          "right_stick_x": AxisMap(3), "right_stick_y": AxisMap(4, -1.0), "right_trigger": AxisMap(5)},
    buttons={"A": 0, "B": 1, "X": 2, "Y": 3, "LB": 4, "RB": 5, "back": 6, "start": 7, "L3": 9, "R3": 10},
    dpad_hat=0,
)

#: A PlayStation-style pad under SDL2's game-controller mapping (the d-pad as buttons 11-14).
PLAYSTATION = PadLayout(
    "playstation",
    axes={"left_stick_x": AxisMap(0), "left_stick_y": AxisMap(1, -1.0), "left_trigger": AxisMap(4),
          "right_stick_x": AxisMap(2), "right_stick_y": AxisMap(3, -1.0), "right_trigger": AxisMap(5)},
    buttons={"A": 0, "B": 1, "X": 2, "Y": 3, "back": 4, "start": 6, "L3": 7, "R3": 8, "LB": 9, "RB": 10,
             "dpad_up": 11, "dpad_down": 12, "dpad_left": 13, "dpad_right": 14},
    dpad_hat=None,
)

#: Pad layouts by name.
LAYOUTS: Mapping[str, PadLayout] = {"xbox": XBOX, "playstation": PLAYSTATION}


def _stick_pair(x: float, y: float, dead: float) -> tuple[float, float]:
    r = math.hypot(x, y)
    if r < dead:
        return 0.0, 0.0
    return x, y


def pad_state(layout: PadLayout, axes: Sequence[float], buttons: Sequence[bool],
              hats: Sequence[tuple[int, int]] = ()) -> GamepadState:
    """The standard state of raw readings: ``axes`` (pygame's -1..1 per index), ``buttons`` (pressed per
    index), ``hats`` ((x, y) per hat, y = 1 up). Indices a pad lacks read released."""

    def raw(i: int) -> float:
        return float(axes[i]) if 0 <= i < len(axes) and math.isfinite(float(axes[i])) else math.nan

    values: dict[str, float] = {}
    for control, m in layout.axes.items():
        v = raw(m.index)
        if math.isnan(v):
            continue
        lo, _ = axis_range(control)
        values[control] = (v + 1.0) / 2.0 if lo == 0.0 else m.sign * v + 0.0
    for side in ("left", "right"):
        x, y = values.get(f"{side}_stick_x", 0.0), values.get(f"{side}_stick_y", 0.0)
        values[f"{side}_stick_x"], values[f"{side}_stick_y"] = _stick_pair(x, y, layout.dead_zone)
    for trig in ("left_trigger", "right_trigger"):
        if values.get(trig, 0.0) < layout.dead_zone:
            values[trig] = 0.0
    pressed = {b for b, i in layout.buttons.items() if 0 <= i < len(buttons) and buttons[i]}
    if layout.dpad_hat is not None and 0 <= layout.dpad_hat < len(hats):
        hx, hy = hats[layout.dpad_hat]
        pressed |= {n for n, on in (("dpad_left", hx < 0), ("dpad_right", hx > 0), ("dpad_down", hy < 0),
                                    ("dpad_up", hy > 0)) if on}
    return GamepadState(values, frozenset(pressed))


def _pygame() -> Any:
    os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")
    try:
        import pygame
    except ImportError:
        raise DeviceError("the gamepad and keyboard devices need pygame: pip install 'autoop[teleop]' (or "
                          "pip install pygame)") from None
    return pygame


class PygameGamepad:
    """The joystick ``index`` through pygame, read as ``layout`` (:data:`LAYOUTS`)."""

    def __init__(self, index: int = 0, layout: str = "xbox") -> None:
        if layout not in LAYOUTS:
            raise UnknownNameError("pad layout", layout, tuple(LAYOUTS))
        self.layout = LAYOUTS[layout]
        pg = _pygame()
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # the event pump needs a video driver, not a window
        pg.display.init()
        pg.joystick.init()
        count = pg.joystick.get_count()
        if count <= index:
            pg.quit()
            raise DeviceError(f"no joystick {index} connected (pygame sees {count}); plug in a gamepad, or use "
                              "--device keyboard or --device scripted --script FILE")
        self._pg = pg
        self._js = pg.joystick.Joystick(index)
        self._js.init()
        self.name = self._js.get_name()

    def poll(self, t: float) -> GamepadState:
        self._pg.event.pump()
        js = self._js
        return pad_state(self.layout, [js.get_axis(i) for i in range(js.get_numaxes())],
                         [bool(js.get_button(i)) for i in range(js.get_numbuttons())],
                         [tuple(js.get_hat(i)) for i in range(js.get_numhats())])

    def close(self) -> None:
        self._pg.joystick.quit()
        self._pg.quit()


#: Keyboard key (pygame key name) -> (control, value) for an axis, or a button name.
KEYMAP: Mapping[str, tuple[str, float] | str] = {
    "w": ("left_stick_y", 1.0), "s": ("left_stick_y", -1.0),
    "d": ("left_stick_x", 1.0), "a": ("left_stick_x", -1.0),
    "i": ("right_stick_y", 1.0), "k": ("right_stick_y", -1.0),
    "l": ("right_stick_x", 1.0), "j": ("right_stick_x", -1.0),
    "space": ("left_trigger", 1.0),  # the dead-man: hold space
    "e": ("right_trigger", 1.0),
    "left shift": "LB", "tab": "RB",
    "1": "A", "2": "B", "3": "X", "4": "Y",
    "up": "dpad_up", "down": "dpad_down", "left": "dpad_left", "right": "dpad_right",
    "return": "start", "backspace": "back",
}


def keyboard_state(keys: Sequence[str] | frozenset[str], keymap: Mapping[str, tuple[str, float] | str] = KEYMAP
                   ) -> GamepadState:
    """The standard state of the keys held (pygame key names); opposite keys of one axis cancel."""
    values: dict[str, float] = {}
    pressed: set[str] = set()
    for key in keys:
        target = keymap.get(key)
        if target is None:
            continue
        if isinstance(target, str):
            pressed.add(target)
        else:
            control, v = target
            values[control] = values.get(control, 0.0) + v
    return GamepadState({c: max(-1.0, min(1.0, v)) for c, v in values.items()}, frozenset(pressed))


@dataclass
class KeyboardDevice:
    """Keys held in a small pygame window (see :data:`KEYMAP`); needs a display."""

    keymap: Mapping[str, tuple[str, float] | str] = field(default_factory=lambda: dict(KEYMAP))

    def __post_init__(self) -> None:
        pg = _pygame()
        try:
            pg.display.init()
            if pg.display.get_driver() in ("dummy", "offscreen"):
                raise pg.error(f"SDL video driver {pg.display.get_driver()!r} shows no window")
            pg.display.set_mode((360, 80))
            pg.display.set_caption("autoop teleop: hold space (dead-man), WASD/IJKL sticks, Tab mode, Esc quits")
        except pg.error as e:
            pg.quit()
            raise DeviceError(f"the keyboard device needs a display ({e}); use --device scripted --script FILE "
                              "for a headless session") from None
        self._pg = pg

    def poll(self, t: float) -> GamepadState:
        pg = self._pg
        for event in pg.event.get():
            if event.type == pg.QUIT or (event.type == pg.KEYDOWN and event.key == pg.K_ESCAPE):
                raise KeyboardInterrupt("keyboard device closed")
        state = pg.key.get_pressed()
        held = [name for name in self.keymap if state[pg.key.key_code(name)]]
        return keyboard_state(held, self.keymap)

    def close(self) -> None:
        self._pg.quit()
