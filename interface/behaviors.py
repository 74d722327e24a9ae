"""The behavior catalog: discrete, button-triggered animations.

A behavior is an *event*: the operator presses its button on one frame and the robot's animation engine
plays the clip for about ``duration`` seconds. Datasets and the model use integer behavior ids, where
``0`` is the implicit ``none`` (no event on that frame) and catalog entries are numbered from 1.

Each mood uses a subset of the catalog (at most :data:`MAX_BEHAVIORS_PER_MOOD`, plus ``none``): the
model masks the classes a mood does not use. A behavior may only start in the modes it lists.
"""

from __future__ import annotations

from dataclasses import dataclass

from interface.channels import BUTTONS, MODE_TOGGLE_BUTTON, MODIFIER_BUTTON
from interface.errors import UnknownNameError, ValidationError
from interface.modes import MODES
from interface.moods import MOODS

#: Name of the implicit "no event" class, id 0.
NONE: str = "none"
#: At most this many behaviors per mood, not counting ``none`` (the paper: "up to 8").
MAX_BEHAVIORS_PER_MOOD: int = 8


@dataclass(frozen=True)
class Behavior:
    """One catalog entry.

    Attributes:
        id: integer class id, >= 1 (0 is ``none``).
        name: snake_case name.
        button: the gamepad button that triggers it, ``"LB+A"`` for a chord with the modifier.
        duration: nominal clip length in seconds.
        modes: modes it may start in.
        moods: moods whose operator uses it.
        description: what the robot does.
    """

    id: int
    name: str
    button: str
    duration: float
    modes: tuple[str, ...]
    moods: tuple[str, ...]
    description: str

    def __post_init__(self) -> None:
        for part in self.button.split("+"):
            if part not in BUTTONS:
                raise UnknownNameError("gamepad button", part, BUTTONS, f"behavior {self.name}")
        if self.button in (MODE_TOGGLE_BUTTON, MODIFIER_BUTTON):
            raise ValueError(f"behavior {self.name}: button {self.button} is reserved")
        for m in self.modes:
            if m not in MODES:
                raise UnknownNameError("mode", m, MODES, f"behavior {self.name}")
        for m in self.moods:
            if m not in MOODS:
                raise UnknownNameError("mood", m, MOODS, f"behavior {self.name}")
        if not self.duration > 0:
            raise ValueError(f"behavior {self.name}: duration must be positive")


_BOTH = ("walk", "stand")
_STAND = ("stand",)

CATALOG: tuple[Behavior, ...] = (
    Behavior(1, "dance", "A", 4.0, _STAND, ("happy",), "rhythmic side-to-side sway with bobbing head"),
    Behavior(2, "jump", "B", 1.2, _STAND, ("happy",), "small two-footed hop in place"),
    Behavior(3, "spin", "X", 6.0, _STAND, ("happy",), "turns in place, stepping (half a turn or more)"),
    Behavior(4, "nod", "Y", 1.0, _BOTH, ("default", "happy", "shy"), "head nods twice"),
    Behavior(5, "head_shake", "dpad_left", 1.2, _BOTH, ("sad", "angry"), "head shakes left-right"),
    Behavior(6, "stomp", "dpad_down", 1.0, _STAND, ("angry",), "stamps one foot"),
    Behavior(7, "sigh", "dpad_up", 2.0, _BOTH, ("sad",), "slow sink of torso and head, then recovery"),
    Behavior(8, "peek", "dpad_right", 1.5, _STAND, ("shy",), "leans and looks up briefly, then looks away"),
    Behavior(9, "look_away", "LB+dpad_left", 1.5, _BOTH, ("sad", "shy"), "turns the head away from the human"),
    Behavior(10, "wiggle", "LB+A", 1.5, _STAND, ("happy",), "quick excited wiggle of torso and head"),
    Behavior(11, "hop", "LB+B", 0.8, _STAND, ("happy",), "single quick hop"),
    Behavior(12, "huff", "LB+X", 1.2, _STAND, ("angry",), "sharp head-up snort with torso recoil"),
    Behavior(13, "bow", "LB+Y", 1.5, _STAND, ("default",), "greeting bow of torso and head"),
    Behavior(14, "look_around", "LB+dpad_up", 2.5, _BOTH, ("default",), "scans the surroundings with the head"),
    Behavior(15, "cower", "LB+dpad_down", 1.5, _STAND, ("shy",), "crouches and ducks the head"),
)

#: Behavior names by id: ``BEHAVIOR_NAMES[0] == "none"``, ``BEHAVIOR_NAMES[b.id] == b.name``.
BEHAVIOR_NAMES: tuple[str, ...] = (NONE,) + tuple(b.name for b in CATALOG)
#: Number of behavior classes including ``none``.
NUM_BEHAVIOR_CLASSES: int = len(BEHAVIOR_NAMES)

_BY_NAME: dict[str, Behavior] = {b.name: b for b in CATALOG}


def behavior(name: str, where: str | None = None) -> Behavior:
    """The catalog entry called ``name`` (``none`` is not an entry: it is no event)."""
    try:
        return _BY_NAME[name]
    except KeyError:
        raise UnknownNameError("behavior", name, BEHAVIOR_NAMES, where) from None


def behavior_id(name: str | None, where: str | None = None) -> int:
    """Integer id of a behavior name; ``None`` and ``"none"`` are 0."""
    if name is None or name == NONE:
        return 0
    return behavior(name, where).id


def behavior_name(index: int, where: str | None = None) -> str:
    """Name of an integer behavior id (0 -> ``"none"``)."""
    if isinstance(index, bool) or int(index) != index or not 0 <= int(index) < NUM_BEHAVIOR_CLASSES:
        raise ValidationError("behavior", index, f"behavior id must be in 0..{NUM_BEHAVIOR_CLASSES - 1}", where)
    return BEHAVIOR_NAMES[int(index)]


def behaviors_for_mood(mood: str) -> tuple[Behavior, ...]:
    """Catalog entries the operator uses in ``mood``."""
    if mood not in MOODS:
        raise UnknownNameError("mood", mood, MOODS)
    return tuple(b for b in CATALOG if mood in b.moods)


def mood_behavior_mask(mood: str) -> tuple[bool, ...]:
    """Per-class mask of length :data:`NUM_BEHAVIOR_CLASSES`: True where ``mood`` may emit that class.

    ``none`` (id 0) is always allowed.
    """
    allowed = {0} | {b.id for b in behaviors_for_mood(mood)}
    return tuple(i in allowed for i in range(NUM_BEHAVIOR_CLASSES))


def check_behavior_mode(name: str | None, mode: str, where: str | None = None) -> None:
    """Raise :class:`ValidationError` if behavior ``name`` may not start in ``mode``."""
    if name is None or name == NONE:
        return
    b = behavior(name, where)
    if mode not in b.modes:
        raise ValidationError(
            "behavior", name, f"may only start in mode(s) {', '.join(b.modes)}, not in {mode!r}", where
        )


def _check_catalog() -> None:
    ids = [b.id for b in CATALOG]
    assert ids == list(range(1, len(CATALOG) + 1)), "behavior ids must be 1..K in catalog order"
    buttons = [b.button for b in CATALOG]
    assert len(set(buttons)) == len(buttons), "two behaviors share a button"
    for mood in MOODS:
        n = len(behaviors_for_mood(mood))
        assert 1 <= n <= MAX_BEHAVIORS_PER_MOOD, f"mood {mood} uses {n} behaviors"


_check_catalog()
