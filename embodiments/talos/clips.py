"""TALOS behavior clips: neck, torso and arm offsets (rad) over the walker, blended in and out.

The gaze, lean and stepping behaviors (``nod``, ``head_shake``, ``peek``, ``look_away``, ``look_around``,
``bow``, ``sigh``, ``cower``, ``spin``, ``stomp``) are not here: TALOS plays the task-space definitions of
:mod:`embodiments.task_space`, retargeted onto its neck and arms and stepped by the walker."""

from __future__ import annotations

from collections.abc import Callable

from embodiments.behavior_player import bump as _bump
from embodiments.behavior_player import wave as _sin


def _arms(i: int, value: float, mirror: float = 1.0) -> dict[str, float]:
    return {f"arm_left_{i}_joint": value, f"arm_right_{i}_joint": mirror * value}


CLIPS: dict[str, Callable[[float], dict[str, float]]] = {
    "dance": lambda p: {"torso_1_joint": 0.25 * _sin(p, 2), **_arms(2, 0.5 * (1 + _sin(p, 4)) / 2, -1.0),
                        **_arms(4, -0.6 * _bump(p))},
    "wiggle": lambda p: {"torso_1_joint": 0.15 * _sin(p, 6), **_arms(2, 0.3 * _bump(p), -1.0)},
    "huff": lambda p: {"head_1_joint": -0.15 * _bump(p / 0.4), **_arms(4, -0.8 * _bump(p / 0.4))},
    "jump": lambda p: {**_arms(2, 0.6 * _bump(p), -1.0), "head_1_joint": -0.15 * _bump(p)},
    "hop": lambda p: {**_arms(2, 0.4 * _bump(p), -1.0)},
}
#: Behaviors TALOS does not play, and why (none: every catalog behavior has a clip or a task-space definition).
UNSUPPORTED: dict[str, str] = {}
