"""Moods the operator expresses (the paper's Table I).

A mood is a per-session label: one recording, one mood. Datasets store moods as LeRobot *tasks*, with
``task_index`` equal to the mood's position in :data:`MOODS`.
"""

from __future__ import annotations

from dataclasses import dataclass

from interface.errors import UnknownNameError


@dataclass(frozen=True)
class Mood:
    """One mood and the operator's description of it (the paper's Table I)."""

    name: str
    description: str


MOOD_TABLE: tuple[Mood, ...] = (
    Mood("default", "Follows the human, retreats if the human walks toward it, looks at the human in stand mode."),
    Mood("happy", "Turns in circles, runs after the human, often dances or jumps."),
    Mood("sad", "Walks away from the human, shakes its head, looks mostly down at the ground."),
    Mood("angry", "Ignores the human, walks away if approached, shakes its head, occasional angry animations."),
    Mood("shy", "Approaches carefully, stops now and then, looks at the ground, avoids eye contact."),
)

#: Mood names in index order.
MOODS: tuple[str, ...] = tuple(m.name for m in MOOD_TABLE)


def mood_index(name: str, where: str | None = None) -> int:
    """Integer code of a mood name (its LeRobot ``task_index``)."""
    try:
        return MOODS.index(name)
    except ValueError:
        raise UnknownNameError("mood", name, MOODS, where) from None


def mood_name(index: int, where: str | None = None) -> str:
    """Mood name of an integer code."""
    if isinstance(index, bool) or int(index) != index or not 0 <= int(index) < len(MOODS):
        raise UnknownNameError("mood index", index, [str(i) for i in range(len(MOODS))], where)
    return MOODS[int(index)]
