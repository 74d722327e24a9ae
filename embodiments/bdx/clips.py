"""Behavior clips of the biped: short animations blended over the locomotion posture.

A clip maps its phase (0..1 over its duration) to offsets of the posture the controller already holds:
torso pitch/roll and height (through the legs), neck joint angles, and optionally a stepping command
(``step``, ``swing_height``: what the task-space ``spin`` and ``stomp`` of :mod:`embodiments.task_space`
become on this robot). Offsets fade in and out over ``BLEND`` seconds, so starting or ending a clip never
jumps a joint target.

``jump`` and ``hop`` are crouch-and-extend bounces with the feet kept on the ground: a flight phase is
beyond this walking controller, and we do not pretend otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from embodiments.behavior_player import ClipPlayer
from embodiments.behavior_player import bump as _bump
from embodiments.behavior_player import wave as _sin
from embodiments.task_space import TASK_CLIPS, TaskFrame

BLEND = 0.2  # s


@dataclass(frozen=True)
class ClipFrame:
    """Offsets at one instant (rad, m); ``step`` = (vx, vy, yaw_rate, energy) to step with, or None."""

    torso_pitch: float = 0.0
    torso_roll: float = 0.0
    height: float = 0.0
    neck_pitch: float = 0.0
    head_pitch: float = 0.0
    head_yaw: float = 0.0
    head_roll: float = 0.0
    step: tuple[float, float, float, float] | None = None
    swing_height: float | None = None

    def scaled(self, w: float) -> ClipFrame:
        return ClipFrame(self.torso_pitch * w, self.torso_roll * w, self.height * w, self.neck_pitch * w,
                         self.head_pitch * w, self.head_yaw * w, self.head_roll * w, self.step, self.swing_height)




CLIPS: dict[str, Callable[[float], ClipFrame]] = {
    "dance": lambda p: ClipFrame(torso_roll=0.06 * _sin(p, 4), height=-0.012 * (1 + _sin(p, 8)) / 2,
                                 head_roll=-0.25 * _sin(p, 4), head_pitch=0.15 * _sin(p, 8), head_yaw=0.3 * _sin(p, 2)),
    "jump": lambda p: ClipFrame(height=-0.05 * _bump(p / 0.6) + 0.008 * _bump((p - 0.6) / 0.3),
                                torso_pitch=0.12 * _bump(p / 0.6), head_pitch=-0.3 * _bump((p - 0.5) / 0.4)),
    "wiggle": lambda p: ClipFrame(torso_roll=0.03 * _sin(p, 6), head_roll=0.3 * _sin(p, 6), head_yaw=0.2 * _sin(p, 3)),
    "hop": lambda p: ClipFrame(height=-0.04 * _bump(p / 0.6) + 0.006 * _bump((p - 0.6) / 0.35),
                               torso_pitch=0.08 * _bump(p / 0.6)),
    "huff": lambda p: ClipFrame(torso_pitch=-0.08 * _bump(p / 0.4), head_pitch=-0.45 * _bump(p / 0.4),
                                neck_pitch=-0.15 * _bump(p / 0.4)),
}


def player() -> ClipPlayer[ClipFrame | TaskFrame]:
    """The biped's behavior player: its clips and the task-space behaviors (:mod:`embodiments.task_space`:
    ``nod``, ``head_shake``, ``peek``, ``look_away``, ``look_around``, ``bow``, ``sigh``, ``cower``, ``spin``,
    ``stomp``), retargeted onto the neck, their lean, crouch and stepping through the legs."""
    return ClipPlayer({**CLIPS, **TASK_CLIPS}, BLEND)
