"""The numbers the contract suite (``tests/test_embodiment_contract.py``) holds every robot to, each with
its reason (docs/embodiments.md, "What the contract checks"). Motion thresholds scale with what the robot
declares, so a slow robot passes if it does what it declares, and a robot that declares walking
unsupported passes the walking checks by skipping them.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ContractThresholds:
    """Attributes:
        command_fraction: the sign checks command this share of a channel's normalized range: well inside
            it, so a robot's top speed is not what is tested.
        seconds: how long they hold the command (s). Walking robots take up to ~1 s to start stepping
            (TALOS's first ZMP shift waits 0.6 s and takes 0.45 s).
        min_progress: the robot must cover at least this share of the declared speed x ``seconds`` along
            the commanded axis (m or rad). It checks the sign and that the command is obeyed at all, not
            tracking: tracking is ``autoop embodiment check``'s job.
        head_tolerance: stand-mode head angle error allowed after 1 s at 70 % of the range (rad); the
            check probe's target for head tracking is the same 0.1 rad.
        deadman_seconds: time without commands after which the robot must stand still (s): the safety
            layer's dead-man timeout (0.5 s) plus time to stop from a walk.
        deadman_drift: root motion allowed over the last second of that time (m): feet settling, not
            walking.
        unsupported_drift, unsupported_turn: how far (m, rad) a robot may move over ``seconds`` of a walk
            command on a channel it declares unsupported: stepping in place drifts a little, walking does not
            stay under it.
    """

    command_fraction: float = 0.8
    seconds: float = 4.0
    min_progress: float = 0.25
    head_tolerance: float = 0.1
    deadman_seconds: float = 2.5
    deadman_drift: float = 0.08
    unsupported_drift: float = 0.1
    unsupported_turn: float = 0.1


THRESHOLDS = ContractThresholds()
