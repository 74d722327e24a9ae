"""Running a trained command model on a robot: the 50 Hz streaming predictor.

Public API: :class:`StreamingPredictor`, :class:`RuntimeConfig`, :class:`RuntimeStats`, and
:func:`plan_together` (the plans of several predictors in one batched model call).
"""

from autoop.runtime.predictor import RuntimeConfig, RuntimeStats, StreamingPredictor, plan_together

__all__ = ["RuntimeConfig", "RuntimeStats", "StreamingPredictor", "plan_together"]
