"""Gamepad state -> operator-interface command, through the schema's per-mode bindings.

The rules, all from :mod:`interface` (nothing is bound here):

* **Sticks and triggers.** In the current mode each channel reads its :class:`~interface.channels.Binding`
  (``inverted`` flips the sign); a channel with no binding in the mode stays neutral.
* **The modifier layer.** While :data:`~interface.channels.MODIFIER_BUTTON` (``LB``) is held, a control
  that has a modifier binding in the mode drives that channel instead of its plain one (``LB`` + left
  stick y in walk moves ``head.height``, not ``walk.vx``); a control without a second-layer binding keeps
  its plain channel. Released, modifier bindings are inactive.
* **Mode.** :data:`~interface.channels.MODE_TOGGLE_BUTTON` (``RB``) toggles walk/stand on its press edge;
  the new mode holds from that frame on (the sticks are read through its bindings on the same frame).
* **Behaviors.** A behavior fires on the press edge of its button (one event per press, held buttons do
  not repeat); a chord ``LB+A`` fires when ``A`` is pressed while ``LB`` is held (and then ``A`` alone does
  not). A press is dropped, and counted by reason, when the behavior may not start in the mode
  (:func:`interface.check_behavior_mode`), when the session's mood does not use it (the model masks the
  classes a mood does not use, so a recording stays inside them), or when the robot does not play it. At
  most one behavior per frame: the first in catalog order; the others count as ``same_frame``.

:class:`GamepadMapper` holds the only state (the mode and the buttons held on the last frame).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from autoop.teleop.devices import GamepadState
from interface.behaviors import CATALOG, behaviors_for_mood
from interface.channels import CHANNELS, MODE_TOGGLE_BUTTON, MODIFIER_BUTTON
from interface.command import CommandFrame
from interface.errors import UnknownNameError
from interface.modes import MODES, SAFE_MODE
from interface.moods import MOODS
from interface.validation import NEUTRAL


def axes_for(state: GamepadState, mode: str) -> np.ndarray:
    """The 10 channel values (vector order, normalized) that ``state`` drives in ``mode``."""
    if mode not in MODES:
        raise UnknownNameError("mode", mode, MODES)
    layer = state.held(MODIFIER_BUTTON)
    second = {c.bindings[mode].control for c in CHANNELS
              if c.bindings[mode] is not None and c.bindings[mode].modifier == MODIFIER_BUTTON}
    out = NEUTRAL.copy()
    for i, c in enumerate(CHANNELS):
        b = c.bindings[mode]
        if b is None:
            continue
        if b.modifier is not None:
            active = state.held(b.modifier)
        else:
            active = not (layer and b.control in second)
        if active:
            v = state.axis(b.control)
            out[i] = -v if b.inverted else v
    return out


def pressed_behaviors(pressed_now: frozenset[str], pressed_before: frozenset[str]) -> list[str]:
    """Behaviors whose button has its press edge between two frames, in catalog order (chords by the
    press of their last button while the others are held)."""
    edges = pressed_now - pressed_before
    out = []
    chorded = {b.button.split("+")[-1] for b in CATALOG if "+" in b.button}
    for b in CATALOG:
        parts = b.button.split("+")
        if parts[-1] not in edges or not all(p in pressed_now for p in parts[:-1]):
            continue
        if len(parts) == 1 and MODIFIER_BUTTON in pressed_now and parts[0] in chorded:
            continue  # LB + A is the chord, not A
        out.append(b.name)
    return out


@dataclass(frozen=True)
class MappedTick:
    """One frame of the mapping: the command and the behavior presses it dropped (name, reason)."""

    frame: CommandFrame
    dropped: tuple[tuple[str, str], ...] = ()
    toggled: bool = False


@dataclass
class MappingStats:
    """Counts since the mapper was made: mode toggles, behaviors fired, presses dropped by reason."""

    toggles: int = 0
    behaviors: dict[str, int] = field(default_factory=dict)
    dropped: dict[str, int] = field(default_factory=dict)


class GamepadMapper:
    """Turns a stream of gamepad states into command frames (see the module docstring).

    Args:
        mood: the session's mood (its behaviors are the ones a press may fire).
        playable: behaviors the robot plays (its ``capabilities().behaviors``); None: the whole catalog.
        mode: the mode to start in (default the safe ``stand``).
    """

    def __init__(self, mood: str, playable: Iterable[str] | None = None, mode: str = SAFE_MODE) -> None:
        if mood not in MOODS:
            raise UnknownNameError("mood", mood, MOODS)
        self.mood = mood
        self.mood_behaviors = frozenset(b.name for b in behaviors_for_mood(mood))
        self.playable = None if playable is None else frozenset(playable)
        self.stats = MappingStats()
        self.sync(GamepadState(), mode)

    def sync(self, state: GamepadState, mode: str) -> None:
        """Take ``mode`` and the buttons of ``state`` as held already (no edges on the next frame): when the
        operator takes over, or after the dead-man was released."""
        if mode not in MODES:
            raise UnknownNameError("mode", mode, MODES)
        self.mode = mode
        self._before = state.pressed

    def step(self, t: float, state: GamepadState) -> MappedTick:
        """The command of the frame at ``t`` (s) from ``state``."""
        edges = state.pressed - self._before
        toggled = MODE_TOGGLE_BUTTON in edges
        if toggled:
            self.mode = "stand" if self.mode == "walk" else "walk"
            self.stats.toggles += 1
        fired: str | None = None
        dropped: list[tuple[str, str]] = []
        for name in pressed_behaviors(state.pressed, self._before):
            why = self._refusal(name)
            if why is None and fired is not None:
                why = "same_frame"
            if why is None:
                fired = name
            else:
                dropped.append((name, why))
                self.stats.dropped[why] = self.stats.dropped.get(why, 0) + 1
        if fired is not None:
            self.stats.behaviors[fired] = self.stats.behaviors.get(fired, 0) + 1
        self._before = state.pressed
        return MappedTick(CommandFrame(t, axes_for(state, self.mode), self.mode, fired), tuple(dropped), toggled)

    def _refusal(self, name: str) -> str | None:
        b = next(x for x in CATALOG if x.name == name)
        if self.mode not in b.modes:
            return "mode"
        if name not in self.mood_behaviors:
            return "mood"
        if self.playable is not None and name not in self.playable:
            return "robot"
        return None
