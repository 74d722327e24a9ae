"""G1 behavior clips: arm and waist offsets (rad) over the walking policy, blended in and out.

The policy keeps the legs balanced; the clips move only the waist (within the same safe ranges as the head
channels) and the arms, so they never ask the legs for anything the policy was not trained on. On the
generic walker G1 plays the task-space definitions (:mod:`embodiments.task_space`) of the behaviors that
have one, ``spin`` and ``stomp`` included, and these clips for the rest.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from embodiments.behavior_player import ClipPlayer
from embodiments.behavior_player import bump as _bump
from embodiments.behavior_player import wave as _sin

BLEND = 0.25  # s




def _both(joint: str, value: float, mirror: float = 1.0) -> dict[str, float]:
    return {f"left_{joint}_joint": value, f"right_{joint}_joint": mirror * value}


CLIPS: dict[str, Callable[[float], dict[str, float]]] = {
    "dance": lambda p: {"waist_roll_joint": 0.1 * _sin(p, 4), "waist_yaw_joint": 0.25 * _sin(p, 2),
                        **_both("shoulder_roll", 0.6 * (1 + _sin(p, 4)) / 2, -1.0), **_both("elbow", 0.6 * _bump(p))},
    "jump": lambda p: {**_both("shoulder_pitch", -1.2 * _bump(p)), "waist_pitch_joint": -0.1 * _bump(p)},
    "nod": lambda p: {"waist_pitch_joint": 0.15 * max(0.0, _sin(p, 2))},
    "head_shake": lambda p: {"waist_yaw_joint": 0.3 * _sin(p, 2.5)},
    "stomp": lambda p: {**_both("shoulder_pitch", 0.4 * _bump(p)), "waist_pitch_joint": 0.1 * _bump(p)},
    "sigh": lambda p: {"waist_pitch_joint": 0.25 * _bump(p), **_both("shoulder_roll", -0.1 * _bump(p), -1.0)},
    "peek": lambda p: {"waist_roll_joint": 0.12 * _bump(p), "waist_yaw_joint": 0.3 * _bump(p)},
    "look_away": lambda p: {"waist_yaw_joint": 0.45 * _bump(p)},
    "wiggle": lambda p: {"waist_roll_joint": 0.1 * _sin(p, 6), **_both("shoulder_roll", 0.3 * _bump(p), -1.0)},
    "hop": lambda p: {**_both("shoulder_pitch", -0.8 * _bump(p))},
    "huff": lambda p: {"waist_pitch_joint": -0.1 * _bump(p / 0.4), **_both("elbow", 0.8 * _bump(p / 0.4))},
    "bow": lambda p: {"waist_pitch_joint": 0.3 * _bump(p), **_both("shoulder_pitch", 0.3 * _bump(p))},
    "look_around": lambda p: {"waist_yaw_joint": 0.45 * np.sin(2 * np.pi * p) * _bump(p)},
    "cower": lambda p: {"waist_pitch_joint": 0.25 * _bump(p), **_both("elbow", 1.0 * _bump(p)),
                        **_both("shoulder_pitch", -0.5 * _bump(p))},
}
#: Behaviors G1 does not play on Unitree's policy, and why (the walker plays them all).
UNSUPPORTED = {"spin": "turning in place is a walking command for this policy; a clip cannot ask for it"}


def player() -> ClipPlayer[dict[str, float]]:
    """G1's behavior player: joint name -> offset (rad)."""
    return ClipPlayer(CLIPS, BLEND)
