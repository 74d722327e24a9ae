"""Training hyper-parameters (:class:`TrainConfig`), its presets and JSON config files.

The paper trains 5000 epochs at batch 128 and learning rate 1e-4. 5000 epochs of the ~110k windows of the
37-minute dataset are ~4 million steps, out of reach on a CPU, so training here is counted in optimizer
*steps*. The batch size is the paper's; the learning rate is 5e-4 (we train ~14 epochs, not 5000), and past
commands and modes are perturbed against the copycat problem (:mod:`autoop.train.augment`, docs/model.md).
The optimizer is AdamW without weight decay with gradient clipping at norm 1, as in MDM/CAMDM whose recipe
the paper's model follows.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from autoop.errors import AutoOpError

if TYPE_CHECKING:
    from autoop.model.config import ModelConfig

#: Names of the built-in presets.
TRAIN_PRESETS: tuple[str, ...] = ("default", "paper", "tiny")
#: Learning-rate schedules (``TrainConfig.lr_schedule``).
LR_SCHEDULES: tuple[str, ...] = ("constant", "cosine")


class ConfigError(AutoOpError):
    """A training config (preset name or JSON file) is unknown, unreadable or invalid."""


@dataclass(frozen=True)
class TrainConfig:
    """How to train (units: optimizer steps, windows, metres).

    Attributes:
        model_preset: size preset of the network (``autoop.model.config.PRESETS``).
        model_overrides: ModelConfig fields to change after preset and variant (e.g. ``{"guidance": 2.0}``).
        steps: optimizer steps in total (a rerun with a larger value continues training).
        batch_size: windows per step (the paper's 128).
        lr: AdamW learning rate, constant. 5e-4, five times the paper's 1e-4: the paper trains 5000 epochs,
            we train ~14, and at 1e-4 the person pathway of the model is learned too slowly (docs/model.md).
        weight_decay: AdamW decoupled weight decay.
        grad_clip: largest gradient norm (0 disables clipping).
        ema_decay: decay of the exponential moving average of the weights saved for inference; the
            effective decay ramps up as ``min(ema_decay, (1 + step) / (10 + step))``.
        val_fraction: fraction of the train-split episodes (per mood) held out for validation.
        val_max_windows: at most this many validation windows (evenly spaced) per evaluation.
        eval_every: steps between validation losses (also at the last step).
        checkpoint_every: steps between saved checkpoints (also at the last step and on Ctrl-C).
        log_every: steps averaged into one training-loss point of ``history.json``.
        height_aug: half-width (m) of the uniform per-window offset added to the human z (0 disables).
        command_aug: standard deviation, in units of each channel's standard deviation, of the constant
            per-window offset added to the past commands (0 disables; :mod:`autoop.train.augment`).
        command_aug_prob: fraction of the windows whose past commands are shifted.
        mode_aug_prob: fraction of the windows whose past mode flag is flipped (0 disables).
        stride: frames between window starts.
        lr_schedule: ``"constant"`` (``lr`` throughout) or ``"cosine"`` (``lr`` decayed to 0 over ``steps``
            by half a cosine; more steps into the same run continue on the longer schedule).
        extra_windows: files of label windows added to the training windows (DAgger rounds,
            :mod:`autoop.hri.dagger`); their bytes' hashes join the data fingerprint. A file given k times
            is held once and drawn k times as often (a round weighted k-fold).
        condition_on_operator: condition the model on the operator (``ModelConfig.operators``: the
            training episodes' ``operator`` ids, sorted), beside the mood. A window of ``extra_windows`` is
            learned as the operator who labelled it (a population's DAgger round records one per episode),
            or as "any operator" where the training episodes have no such operator (the scripted one).
    """

    model_preset: str = "default"
    model_overrides: Mapping[str, Any] = field(default_factory=dict)
    steps: int = 6_000
    batch_size: int = 128
    lr: float = 5e-4
    weight_decay: float = 0.0
    grad_clip: float = 1.0
    ema_decay: float = 0.999
    val_fraction: float = 0.15
    val_max_windows: int = 4096
    eval_every: int = 500
    checkpoint_every: int = 500
    log_every: int = 50
    height_aug: float = 0.3
    command_aug: float = 1.0
    command_aug_prob: float = 0.5
    mode_aug_prob: float = 0.0
    stride: int = 1
    lr_schedule: str = "constant"
    extra_windows: tuple[str, ...] = ()
    condition_on_operator: bool = False

    def __post_init__(self) -> None:
        if not isinstance(self.condition_on_operator, bool):
            raise ConfigError(f"train config condition_on_operator: expected true/false, got "
                              f"{self.condition_on_operator!r}")
        for name in ("steps", "batch_size", "val_max_windows", "eval_every", "checkpoint_every", "log_every",
                     "stride"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ConfigError(f"train config {name}: expected a positive integer, got {v!r}")
        for name in ("lr", "weight_decay", "grad_clip", "height_aug", "command_aug"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0.0:
                raise ConfigError(f"train config {name}: expected a non-negative number, got {v!r}")
        if not self.lr > 0:
            raise ConfigError(f"train config lr: must be positive, got {self.lr!r}")
        for name in ("ema_decay", "val_fraction"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v < 1.0:
                raise ConfigError(f"train config {name}: expected a number in [0, 1), got {v!r}")
        for name in ("command_aug_prob", "mode_aug_prob"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ConfigError(f"train config {name}: expected a probability in [0, 1], got {v!r}")
        if not isinstance(self.model_preset, str):
            raise ConfigError(f"train config model_preset: expected a name, got {self.model_preset!r}")
        if not isinstance(self.model_overrides, Mapping):
            raise ConfigError("train config model_overrides: expected a JSON object of model config fields")
        from autoop.model.config import ModelConfig  # imports torch (autoop.model): only when needed

        # operators: from the data; the prior start: set after training, with the prior it needs (autoop defaults)
        allowed = {f.name for f in fields(ModelConfig)} - {"variant", "operators", "prior_step", "prior_heads",
                                                           "prior_channels"}
        unknown = sorted(str(k) for k in self.model_overrides if k not in allowed)
        if unknown:
            raise ConfigError(f"train config model_overrides: unknown model config field(s) {', '.join(unknown)} "
                              f"(known: {', '.join(sorted(allowed))})")
        object.__setattr__(self, "model_overrides", dict(self.model_overrides))
        if self.lr_schedule not in LR_SCHEDULES:
            raise ConfigError(f"train config lr_schedule: expected one of {', '.join(LR_SCHEDULES)}, got "
                              f"{self.lr_schedule!r}")
        if isinstance(self.extra_windows, str) or not all(isinstance(p, str) for p in self.extra_windows):
            raise ConfigError(f"train config extra_windows: expected a list of file paths, got {self.extra_windows!r}")
        object.__setattr__(self, "extra_windows", tuple(self.extra_windows))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every field."""
        d = asdict(self)
        d["model_overrides"] = dict(self.model_overrides)
        d["extra_windows"] = list(self.extra_windows)
        return d

    def lr_at(self, step: int) -> float:
        """The learning rate of optimizer step ``step`` (1-based)."""
        if self.lr_schedule == "cosine":
            return 0.5 * self.lr * (1.0 + math.cos(math.pi * min(step - 1, self.steps) / self.steps))
        return self.lr

    def model_config(self, variant: str) -> ModelConfig:
        """The network's config: preset, then variant, then ``model_overrides``."""
        from autoop.model.config import model_config

        try:
            return replace(model_config(self.model_preset, variant), **self.model_overrides)
        except ValueError as e:
            raise ConfigError(str(e)) from None


def train_preset(name: str) -> TrainConfig:
    """Built-in preset: ``default`` (this project's recipe against the copycat problem, docs/model.md),
    ``paper`` (the paper's stated settings: learning rate 1e-4, batch 128, no past-command perturbation,
    CAMDM-style condition masking at 0.1; the paper trains 5000 epochs, this counts ``steps`` as every
    preset does) or ``tiny`` (seconds, for tests)."""
    if name == "default":
        return TrainConfig()
    if name == "paper":
        return TrainConfig(lr=1e-4, command_aug=0.0, model_overrides={"cond_mask_prob": 0.1})
    if name == "tiny":
        return TrainConfig(model_preset="tiny", steps=40, batch_size=32, eval_every=20, checkpoint_every=20,
                           log_every=5, val_max_windows=256)
    raise ConfigError(f"unknown training preset {name!r} (known: {', '.join(TRAIN_PRESETS)}, or a JSON file)")


def config_from_dict(d: Mapping[str, Any], where: str = "train config") -> TrainConfig:
    """A preset (key ``"preset"``, default ``"default"``) with the other keys as field overrides.

    Unknown keys are refused, naming them.
    """
    if not isinstance(d, Mapping):
        raise ConfigError(f"{where}: expected a JSON object, got {type(d).__name__}")
    d = dict(d)
    base = train_preset(str(d.pop("preset", "default")))
    names = {f.name for f in fields(TrainConfig)}
    unknown = sorted(str(k) for k in d if k not in names)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {', '.join(unknown)} (known: preset, {', '.join(sorted(names))})")
    try:
        return replace(base, **d)
    except ConfigError as e:
        raise ConfigError(f"{where}: {e}") from None


def load_train_config(spec: str) -> TrainConfig:
    """``spec`` is a preset name (:data:`TRAIN_PRESETS`) or the path of a JSON file (see
    :func:`config_from_dict`)."""
    if spec in TRAIN_PRESETS:
        return train_preset(spec)
    path = Path(spec)
    if not path.is_file():
        raise ConfigError(f"{spec}: neither a training preset ({', '.join(TRAIN_PRESETS)}) nor a config file")
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ConfigError(f"{path}: cannot read ({e})") from None
    except json.JSONDecodeError as e:
        raise ConfigError(f"{path}: corrupt JSON ({e})") from None
    return config_from_dict(obj, where=str(path))
