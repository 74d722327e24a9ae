"""Closed-loop evaluation in MuJoCo: the paper's metrics and rollouts with replayed human motion.

Public API: :func:`facing_angle_error`, :func:`tracking_error`, :func:`mean_squared_derivative`,
:func:`rollout`, :func:`rollouts_batched` (several rollouts with batched model calls), :class:`Rollout`,
:class:`ModelPolicy`, :class:`ScriptedPolicy`.
"""

from autoop.eval.metrics import facing_angle_error, facing_angles, mean_squared_derivative, tracking_error
from autoop.eval.rollout import ModelPolicy, Rollout, ScriptedPolicy, rollout, rollouts_batched, start_pose

__all__ = [
    "ModelPolicy", "Rollout", "ScriptedPolicy", "facing_angle_error", "facing_angles", "mean_squared_derivative",
    "rollout", "rollouts_batched", "start_pose", "tracking_error",
]
