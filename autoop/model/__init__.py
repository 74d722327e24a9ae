"""The command model (docs/model.md): a diffusion transformer that imitates the operator.

Public API: :class:`ModelConfig`, :func:`model_config`, :data:`VARIANTS`, :class:`CommandModel`,
:class:`Prediction`, :class:`Normalizer`, :func:`save_checkpoint`, :func:`load_checkpoint`.
"""

from autoop.model.checkpoint import DEFAULT_CHECKPOINT, default_checkpoint, load_checkpoint, save_checkpoint
from autoop.model.config import PRESETS, VARIANTS, ModelConfig, model_config
from autoop.model.model import CommandModel, Prediction
from autoop.model.normalization import Normalizer

__all__ = [
    "DEFAULT_CHECKPOINT", "PRESETS", "VARIANTS", "CommandModel", "ModelConfig", "Normalizer", "Prediction",
    "default_checkpoint", "load_checkpoint", "model_config", "save_checkpoint",
]
