"""Named kinds of simulated people: the training recordings' people and the held-out ones.

A :class:`Scenario` is the range each :class:`~autoop.hri.human.Participant` attribute is sampled from plus
the person's :class:`~autoop.hri.human.Habits`. ``training`` is what every collection records by default;
the others are people the training data does not contain, for the fidelity benchmark
(:mod:`autoop.eval.fidelity_set`, docs/fidelity.md) or for training on them deliberately
(``autoop data collect --scenario``):

- ``outside-ranges``: every style attribute beyond its training range (taller, faster, quicker to turn,
  closer, glancing more).
- ``ignores-robot``: walks, stands, passes and leaves as if no robot were there.
- ``stands-long``: mostly stands still, 15-40 s at a time.
- ``passes-close``: mostly walks past the robot, 0.25-0.5 m beside it, with a small personal space.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from autoop.errors import AutoOpError
from autoop.hri.human import PARTICIPANT_RANGES, Habits


@dataclass(frozen=True)
class Scenario:
    """``ranges``: participant attribute -> (low, high) sampling range; ``habits``: how they treat the robot."""

    name: str
    description: str
    ranges: dict[str, tuple[float, float]] = field(default_factory=lambda: dict(PARTICIPANT_RANGES))
    habits: Habits = field(default_factory=Habits)


def _ranges(**changes: tuple[float, float]) -> dict[str, tuple[float, float]]:
    out = dict(PARTICIPANT_RANGES)
    out.update(changes)
    return out


TRAINING = "training"

SCENARIOS: dict[str, Scenario] = {s.name: s for s in (
    Scenario(TRAINING, "the people of the training recordings (autoop.hri.human.PARTICIPANT_RANGES)"),
    Scenario("outside-ranges", "style attributes beyond the training ranges: head 1.95-2.15 m, walking "
             "1.3-1.45 m/s, accel 1.2-1.8 m/s^2, turning 3-4 rad/s, personal space 0.5-0.8 m, glances 0.5-0.9/s",
             _ranges(head_height=(1.95, 2.15), speed=(1.3, 1.45), accel=(1.2, 1.8), turn_rate=(3.0, 4.0),
                     personal_space=(0.5, 0.8), glance_rate=(0.5, 0.9))),
    Scenario("ignores-robot", "never approaches, circles, watches, glances at or steps away from the robot",
             habits=Habits(reacts=False)),
    Scenario("stands-long", "mostly stands still, 15-40 s at a time",
             habits=Habits(activity_weights=(("stand", 10.0), ("wander", 0.3), ("leave", 0.3), ("circle", 0.2),
                                             ("pass_by", 0.5)),
                           stand_seconds=(15.0, 40.0))),
    Scenario("passes-close", "mostly walks past the robot 0.25-0.5 m beside it; personal space 0.3-0.5 m",
             _ranges(personal_space=(0.3, 0.5)),
             Habits(activity_weights=(("pass_by", 6.0), ("circle", 0.3), ("approach", 0.5)), pass_offset=(0.25, 0.5))),
)}


def scenario(name: str) -> Scenario:
    """The scenario called ``name``; an unknown name is an error that lists the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise AutoOpError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}") from None
