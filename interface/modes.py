"""Control modes of the operator interface.

The operator switches between walking (sticks steer the robot's velocity) and standing (sticks pose the
torso and head in place). Datasets store the mode as its integer index in :data:`MODES`.
"""

from __future__ import annotations

from interface.errors import UnknownNameError

#: Mode names in index order; ``MODES[i]`` is the name of integer mode ``i`` in datasets.
MODES: tuple[str, ...] = ("walk", "stand")

#: The mode the safety layer brings the robot to.
SAFE_MODE: str = "stand"


def mode_index(name: str, where: str | None = None) -> int:
    """Integer code of a mode name, raising :class:`UnknownNameError` for an unknown one."""
    try:
        return MODES.index(name)
    except ValueError:
        raise UnknownNameError("mode", name, MODES, where) from None


def mode_name(index: int, where: str | None = None) -> str:
    """Mode name of an integer code."""
    if isinstance(index, bool) or not 0 <= int(index) < len(MODES) or int(index) != index:
        raise UnknownNameError("mode index", index, [str(i) for i in range(len(MODES))], where)
    return MODES[int(index)]
