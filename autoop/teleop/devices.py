"""Input devices behind one small interface, and the scripted device that replays an event stream.

Every device reads as a *standard gamepad* (:data:`interface.channels.AXES_CONTROLS` and
:data:`interface.channels.BUTTONS`): sticks in [-1, 1] with up and right positive, triggers in [0, 1] with
0 released. :class:`InputDevice` is the whole protocol: ``poll(t)`` gives the state at session time ``t``
(seconds), ``close()`` frees the device. A new device (a SpaceMouse, another pad layout) is one class that
converts its own readings into a :class:`GamepadState`; :data:`DEVICES` names the built-in ones.

The scripted device (:class:`ScriptedDevice`) replays a list of timed events, deterministically (no clock:
the session passes ``t``), for tests and for replaying a recorded input stream. A script is JSON::

    {"events": [
        {"t": 0.0, "axis": "left_trigger", "value": 1.0},   # hold the dead-man trigger
        {"t": 0.5, "axis": "left_stick_y", "value": 1.0},   # stick forward: walk
        {"t": 2.0, "press": "RB"}, {"t": 2.1, "release": "RB"},
        {"t": 4.0, "interrupt": true}                        # Ctrl-C here (KeyboardInterrupt)
    ]}

An event applies from its time on (the first tick with ``t_tick >= t_event``, within 1e-9 s). Events are
kept in time order (ties: file order). ``interrupt`` raises :class:`KeyboardInterrupt` from ``poll``, as a
Ctrl-C in the middle of a session does.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from autoop.errors import AutoOpError
from interface.channels import AXES_CONTROLS, BUTTONS
from interface.errors import UnknownNameError

#: Controls that are triggers ([0, 1]); the other axes are sticks ([-1, 1]).
TRIGGERS: tuple[str, ...] = ("left_trigger", "right_trigger")
#: Tolerance (s) when an event's time is compared with a tick's.
TIME_TOL: float = 1e-9


class DeviceError(AutoOpError):
    """An input device cannot be opened or read (no joystick, no display, a bad script)."""


def axis_range(control: str) -> tuple[float, float]:
    """The value range of a gamepad axis: (0, 1) for a trigger, (-1, 1) for a stick."""
    if control not in AXES_CONTROLS:
        raise UnknownNameError("gamepad control", control, AXES_CONTROLS)
    return (0.0, 1.0) if control in TRIGGERS else (-1.0, 1.0)


@dataclass(frozen=True)
class GamepadState:
    """What a standard gamepad reads at one instant.

    Attributes:
        axes: control name (:data:`AXES_CONTROLS`) -> value; controls not named read 0 (released).
        pressed: names of the buttons (:data:`BUTTONS`) held down.
    """

    axes: Mapping[str, float] = field(default_factory=dict)
    pressed: frozenset[str] = frozenset()

    def __post_init__(self) -> None:
        clean: dict[str, float] = {}
        for name, value in self.axes.items():
            lo, hi = axis_range(name)
            v = float(value)
            if not math.isfinite(v):
                raise DeviceError(f"gamepad axis {name}: not a finite value ({value!r})")
            clean[name] = min(max(v, lo), hi)
        object.__setattr__(self, "axes", clean)
        pressed = frozenset(self.pressed)
        for b in pressed:
            if b not in BUTTONS:
                raise UnknownNameError("gamepad button", b, BUTTONS)
        object.__setattr__(self, "pressed", pressed)

    def axis(self, control: str) -> float:
        """Value of ``control`` (0 when the device did not report it)."""
        axis_range(control)
        return float(self.axes.get(control, 0.0))

    def held(self, button: str) -> bool:
        return button in self.pressed


#: The state of a gamepad nobody touches.
RELEASED = GamepadState()


@runtime_checkable
class InputDevice(Protocol):
    """A source of gamepad states. ``poll`` may raise :class:`KeyboardInterrupt` (the user quits)."""

    def poll(self, t: float) -> GamepadState:
        """The state at session time ``t`` (seconds since the session started)."""
        ...

    def close(self) -> None:
        """Release the device."""
        ...


# ------------------------------------------------------------------------------------------------ script


@dataclass(frozen=True)
class ScriptEvent:
    """One event of a script: at ``t`` (s), set ``axis`` to ``value``, press or release ``button``, or
    ``interrupt`` (Ctrl-C). Exactly one of the three kinds."""

    t: float
    kind: str  # "axis", "press", "release", "interrupt"
    name: str | None = None
    value: float = 0.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.t) or self.t < 0:
            raise DeviceError(f"script event: time must be a finite number >= 0 s, got {self.t!r}")
        if self.kind == "axis":
            lo, hi = axis_range(str(self.name))
            if not (math.isfinite(self.value) and lo <= self.value <= hi):
                raise DeviceError(f"script event at {self.t} s: {self.name} value {self.value!r} outside [{lo}, {hi}]")
        elif self.kind in ("press", "release"):
            if self.name not in BUTTONS:
                raise UnknownNameError("gamepad button", str(self.name), BUTTONS, f"script event at {self.t} s")
        elif self.kind != "interrupt":
            raise DeviceError(f"script event at {self.t} s: unknown kind {self.kind!r}")

    def to_dict(self) -> dict[str, Any]:
        if self.kind == "axis":
            return {"t": self.t, "axis": self.name, "value": self.value}
        if self.kind == "interrupt":
            return {"t": self.t, "interrupt": True}
        return {"t": self.t, self.kind: self.name}


def event_from_dict(d: Mapping[str, Any], where: str = "script") -> ScriptEvent:
    """A :class:`ScriptEvent` from its JSON form (see the module docstring)."""
    if not isinstance(d, Mapping) or "t" not in d:
        raise DeviceError(f"{where}: expected an object with a time 't', got {d!r}")
    kinds = [k for k in ("axis", "press", "release", "interrupt") if k in d]
    unknown = set(d) - {"t", "axis", "value", "press", "release", "interrupt"}
    if len(kinds) != 1 or unknown:
        raise DeviceError(f"{where}: expected 't' and one of axis (+ value), press, release, interrupt; got "
                          f"{sorted(d)}")
    try:
        t = float(d["t"])
        value = float(d.get("value", 0.0))
    except (TypeError, ValueError):
        raise DeviceError(f"{where}: 't' and 'value' must be numbers, got {d!r}") from None
    kind = kinds[0]
    if kind == "axis" and "value" not in d:
        raise DeviceError(f"{where}: an axis event needs a 'value'")
    if kind == "interrupt":
        return ScriptEvent(t, "interrupt")
    return ScriptEvent(t, kind, str(d[kind]), value)


def load_script(path: str | Path) -> list[ScriptEvent]:
    """The events of a JSON script file (``{"events": [...]}`` or a bare list)."""
    path = Path(path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as e:
        raise DeviceError(f"{path}: not a readable JSON input script ({e})") from None
    items = doc.get("events") if isinstance(doc, Mapping) else doc
    if not isinstance(items, list):
        raise DeviceError(f"{path}: expected {{\"events\": [...]}} or a list of events")
    return [event_from_dict(e, f"{path}: event {i}") for i, e in enumerate(items)]


def save_script(path: str | Path, events: Iterable[ScriptEvent]) -> None:
    """Write events as a JSON script that :func:`load_script` reads back."""
    Path(path).write_text(json.dumps({"events": [e.to_dict() for e in events]}, indent=1) + "\n", encoding="utf-8")


class ScriptedDevice:
    """Replays a script: ``poll(t)`` applies every event up to ``t`` (in time order) and returns the state.

    Times must not go backwards between polls. ``duration`` is the time of the last event (s).
    """

    def __init__(self, events: Sequence[ScriptEvent]) -> None:
        self._events = sorted(events, key=lambda e: e.t)  # stable: ties keep file order
        self._next = 0
        self._axes: dict[str, float] = {}
        self._pressed: set[str] = set()
        self._last_t = -math.inf

    @classmethod
    def from_file(cls, path: str | Path) -> ScriptedDevice:
        return cls(load_script(path))

    @property
    def duration(self) -> float:
        return self._events[-1].t if self._events else 0.0

    def poll(self, t: float) -> GamepadState:
        if t < self._last_t - TIME_TOL:
            raise DeviceError(f"scripted device: time went backwards ({t} s after {self._last_t} s)")
        self._last_t = t
        while self._next < len(self._events) and self._events[self._next].t <= t + TIME_TOL:
            e = self._events[self._next]
            self._next += 1
            if e.kind == "interrupt":
                raise KeyboardInterrupt(f"scripted interrupt at {e.t} s")
            if e.kind == "axis":
                self._axes[str(e.name)] = e.value
            elif e.kind == "press":
                self._pressed.add(str(e.name))
            else:
                self._pressed.discard(str(e.name))
        return GamepadState(dict(self._axes), frozenset(self._pressed))

    def close(self) -> None:
        pass


class RecordingDevice:
    """Wraps a device and keeps its changes as script events, so a live session's input replays exactly
    (:meth:`events`, :func:`save_script`)."""

    def __init__(self, device: InputDevice) -> None:
        self.device = device
        self._last = RELEASED
        self._events: list[ScriptEvent] = []

    def poll(self, t: float) -> GamepadState:
        state = self.device.poll(t)
        for name in AXES_CONTROLS:
            if state.axis(name) != self._last.axis(name):
                self._events.append(ScriptEvent(t, "axis", name, state.axis(name)))
        for b in BUTTONS:
            if state.held(b) != self._last.held(b):
                self._events.append(ScriptEvent(t, "press" if state.held(b) else "release", b))
        self._last = state
        return state

    @property
    def duration(self) -> float | None:
        """The wrapped device's script length (s), None for a live device."""
        return getattr(self.device, "duration", None)

    def events(self) -> list[ScriptEvent]:
        return list(self._events)

    def close(self) -> None:
        self.device.close()


# ---------------------------------------------------------------------------------------------- registry


def _scripted(script: str | Path | None = None, **_: Any) -> InputDevice:
    if script is None:
        raise DeviceError("the scripted device needs a script file (--script FILE)")
    return ScriptedDevice.from_file(script)


def _gamepad(index: int = 0, layout: str = "xbox", **_: Any) -> InputDevice:
    from autoop.teleop.pygame_devices import PygameGamepad

    return PygameGamepad(index=index, layout=layout)


def _keyboard(**_: Any) -> InputDevice:
    from autoop.teleop.pygame_devices import KeyboardDevice

    return KeyboardDevice()


#: Device name -> factory (keyword options: ``script``, ``index``, ``layout``; each takes what it needs).
DEVICES: Mapping[str, Callable[..., InputDevice]] = {
    "scripted": _scripted,
    "gamepad": _gamepad,
    "keyboard": _keyboard,
}


def open_device(name: str, **options: Any) -> InputDevice:
    """The device called ``name`` (:data:`DEVICES`), opened with ``options``."""
    try:
        factory = DEVICES[name]
    except KeyError:
        raise UnknownNameError("input device", name, tuple(DEVICES)) from None
    return factory(**options)
