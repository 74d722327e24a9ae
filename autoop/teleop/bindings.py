"""The teleoperation controls that are not part of the operator-interface schema: the dead-man, and the
takeover and hand-back buttons of shared autonomy.

They are session controls, not commands: nothing they do is a channel, a mode or a behavior, so they live
here and not in :mod:`interface` (a dataset records their effect, never the buttons). They must collide
with nothing the schema binds, which :func:`schema_controls` lists and :class:`SessionButtons` checks.

Defaults (standard gamepad names):

* dead-man: ``left_trigger`` held past half-way (the schema binds only ``right_trigger``). Released, no
  command reaches the robot and the robot's own safety layer (:mod:`interface.safety`) stands it after
  its dead-man timeout.
* takeover: ``start`` (the operator drives from the next tick on); hand-back: ``back`` (the model drives
  again). Both act on the press edge.
"""

from __future__ import annotations

from dataclasses import dataclass

from autoop.errors import AutoOpError
from interface.behaviors import CATALOG
from interface.channels import AXES_CONTROLS, BUTTONS, CHANNELS, MODE_TOGGLE_BUTTON, MODIFIER_BUTTON
from interface.errors import UnknownNameError
from interface.modes import MODES

#: Control held for the dead-man (an axis name or a button name).
DEADMAN_CONTROL: str = "left_trigger"
#: An axis dead-man counts as held at or above this value.
DEADMAN_THRESHOLD: float = 0.5
#: Button that hands the robot from the model to the operator (press edge).
TAKEOVER_BUTTON: str = "start"
#: Button that hands the robot back to the model (press edge).
HAND_BACK_BUTTON: str = "back"


def schema_controls() -> frozenset[str]:
    """Every gamepad control and button the schema uses: channel bindings (controls and modifiers), the
    mode toggle, the modifier and every part of every behavior button (chords included)."""
    used = {MODE_TOGGLE_BUTTON, MODIFIER_BUTTON}
    for c in CHANNELS:
        for mode in MODES:
            b = c.bindings[mode]
            if b is not None:
                used.add(b.control)
                if b.modifier:
                    used.add(b.modifier)
    for beh in CATALOG:
        used.update(beh.button.split("+"))
    return frozenset(used)


@dataclass(frozen=True)
class SessionButtons:
    """Where the session controls sit; refused if one collides with the schema or with another.

    Attributes:
        deadman: control held to let commands through (axis or button name); None: no dead-man (every
            command goes through; for a scripted replay that has none).
        deadman_threshold: an axis dead-man is held at or above this value (0..1).
        takeover: button that gives the robot to the operator (shared autonomy).
        hand_back: button that gives it back to the model.
    """

    deadman: str | None = DEADMAN_CONTROL
    deadman_threshold: float = DEADMAN_THRESHOLD
    takeover: str = TAKEOVER_BUTTON
    hand_back: str = HAND_BACK_BUTTON

    def __post_init__(self) -> None:
        names = [n for n in (self.deadman, self.takeover, self.hand_back) if n is not None]
        for n, what in ((self.deadman, "dead-man control"), (self.takeover, "takeover button"),
                        (self.hand_back, "hand-back button")):
            if n is None:
                continue
            known = (*AXES_CONTROLS, *BUTTONS) if what == "dead-man control" else BUTTONS
            if n not in known:
                raise UnknownNameError(what, n, known)
        taken = schema_controls()
        for n in names:
            if n in taken:
                raise AutoOpError(f"session control {n!r} is bound by the operator-interface schema; choose one of "
                                  f"{', '.join(sorted(set(AXES_CONTROLS + BUTTONS) - taken))}")
        if len(set(names)) != len(names):
            raise AutoOpError(f"session controls must differ, got {names}")
        if not 0.0 < self.deadman_threshold <= 1.0:
            raise AutoOpError(f"dead-man threshold must lie in (0, 1], got {self.deadman_threshold!r}")

    def deadman_held(self, state) -> bool:
        """Whether ``state`` (:class:`~autoop.teleop.devices.GamepadState`) holds the dead-man."""
        if self.deadman is None:
            return True
        if self.deadman in AXES_CONTROLS:
            return state.axis(self.deadman) >= self.deadman_threshold
        return state.held(self.deadman)


def binding_table() -> list[str]:
    """The gamepad bindings of the schema and the session controls as markdown table rows (docs/teleop.md
    holds them; a test checks they agree)."""
    rows = ["| control | walk | stand |", "|---|---|---|"]
    for c in CHANNELS:
        cells = [c.bindings[m].describe() if c.bindings[m] is not None else "-" for m in MODES]
        rows.append(f"| {c.name} | {' | '.join(cells)} |")
    rows.append(f"| mode toggle (press) | {MODE_TOGGLE_BUTTON} | {MODE_TOGGLE_BUTTON} |")
    for b in CATALOG:
        cells = [b.button if m in b.modes else "-" for m in MODES]
        rows.append(f"| behavior {b.name} (press) | {' | '.join(cells)} |")
    rows.append(f"| dead-man (hold) | {DEADMAN_CONTROL} >= {DEADMAN_THRESHOLD:g} | {DEADMAN_CONTROL} >= "
                f"{DEADMAN_THRESHOLD:g} |")
    rows.append(f"| takeover from the model (press) | {TAKEOVER_BUTTON} | {TAKEOVER_BUTTON} |")
    rows.append(f"| hand back to the model (press) | {HAND_BACK_BUTTON} | {HAND_BACK_BUTTON} |")
    return rows
