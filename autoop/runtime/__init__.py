"""Running a trained command model on a robot: the 50 Hz streaming predictor.

Public API: :class:`StreamingPredictor`, :class:`RuntimeConfig`, :class:`RuntimeStats`.
"""

from autoop.runtime.predictor import RuntimeConfig, RuntimeStats, StreamingPredictor

__all__ = ["RuntimeConfig", "RuntimeStats", "StreamingPredictor"]
