"""Configuration of the command model: sizes, windows, variant switches, loss weights (docs/model.md).

:func:`model_config` builds a config from a size *preset* (``default``: the paper's sizes; ``tiny``: a
small network for fast tests) and a *variant* (the paper's ablations, docs/model.md "Variants").
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from autoop.model.diffusion import check_temperature, check_variance
from interface.channels import CHANNEL_NAMES
from interface.errors import UnknownNameError


def check_frame_count(value: Any, where: str) -> int:
    """``value`` as a non-negative whole number of frames; a ``ValueError`` naming ``where`` otherwise
    (a bool is refused: ``True`` is not a frame count)."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{where}: expected a non-negative number of frames, got {value!r}")
    return value


#: Variant names, in the order of docs/model.md.
VARIANTS: tuple[str, ...] = ("ours", "transformer", "w_dropout", "wo_human", "wo_commands", "ours50", "ours75")
#: Size presets.
PRESETS: tuple[str, ...] = ("default", "tiny")
#: Values of :attr:`ModelConfig.history_tokens`.
HISTORY_TOKENS: tuple[str, ...] = ("single", "frame")
#: Values of :attr:`ModelConfig.heads_context`.
HEADS_CONTEXT: tuple[str, ...] = ("all", "condition")
#: Model config keys added after checkpoints were shipped, with the value that reproduces those checkpoints'
#: behavior; :meth:`ModelConfig.from_dict` fills them in when absent.
ADDED_LATER: dict[str, Any] = {"mode_switch_weight": 1.0, "discrete": "argmax", "operators": (),
                               "operator_drop": 0.0, "mode_hold": 0.0, "heads_context": "all",
                               "blend_frames": 0, "sampler_variance": "posterior",
                               "sampler_temperature": 1.0, "step_emphasis": 0.0, "step_uniform": 0.0,
                               "prior_step": None, "prior_heads": False, "prior_channels": (),
                               "channel_weights": {}}
#: How the discrete heads can be read at inference (``ModelConfig.discrete``, ``RuntimeConfig.discrete``).
DISCRETE: tuple[str, ...] = ("argmax", "sample", "calibrated")


@dataclass(frozen=True)
class ModelConfig:
    """Hyper-parameters of :class:`autoop.model.CommandModel`.

    Attributes:
        latent_dim: transformer width (tokens are ``latent_dim`` floats).
        ff_dim: feed-forward width of each encoder layer.
        num_heads: attention heads (must divide ``latent_dim``).
        num_layers: encoder layers.
        dropout: dropout inside the encoder layers (attention and feed-forward), as MDM/CAMDM (0.1).
        past_frames: M, frames of human poses and commands conditioned on (50 Hz frames).
        future_frames: N, frames of commands predicted (50 Hz frames).
        diffusion: True for the diffusion model, False for the deterministic ``transformer`` baseline.
        diffusion_steps: T, denoising steps (cosine schedule).
        variant: the variant name this config was built for (one of :data:`VARIANTS`).
        use_human: False replaces the human tokens by the learned null token, always (``wo_human``).
        use_commands: False replaces the past-command tokens by the null token, always (``wo_commands``).
        pe_dropout: dropout applied to the token sequence after the positional encodings (``w_dropout``).
        cond_mask_prob: per-sample probability, in training, of replacing the past-command tokens by the
            null token (classifier-free guidance on past commands). 0.5 by default: half the windows are
            learned from the person alone, against the copycat problem (docs/model.md); with 0.1 the
            person-only model barely used the person.
        guidance: default guidance weight ``w`` in ``x0 = x0_u + w (x0_c - x0_u)``; 1 (the default) runs the
            conditional model alone, one pass. Larger weights lean further on the past commands: smoother
            (MSD 0.38 against 0.52 at w 1.5) but the robot faces and follows the person less (FAE 80.3 against
            78.5 deg, TE 2.00 against 1.81 m; default mood, bdx, docs/model.md).
        residual: the continuous target is the future commands minus the last past command, added back at
            inference (False by default: the commands themselves). Kept as a switch: it fits clean windows
            best (first-frame jumps 0.01) but cannot undo the past-command perturbation the default
            training uses (docs/model.md). Needs past commands (False for ``wo_commands``).
        lambda_behavior: weight of the behavior cross-entropy in the total loss.
        lambda_mode: weight of the mode cross-entropy in the total loss.
        mode_switch_weight: extra weight, in the mode cross-entropy, of the windows whose mode differs from
            the last past frame's (the operator switches there). 1 (the default) weighs every window by its
            class alone. The mode head otherwise learns to repeat the past mode flag: on DAgger windows where
            the operator switches from stand to walk, the shipped checkpoint gave p(walk) 0.05 (default mood)
            and 0.001 (shy), hardly more than where it stays (docs/model.md). The runtime's ``sample``
            read-out divides the weight out again (``p_c ~ q_c / (w_c s)`` for the class that switches).
        discrete: the default read-out of the discrete heads at inference, as ``guidance`` is the default
            guidance weight: ``"argmax"``, ``"sample"`` or ``"calibrated"`` (sampled from the heads' fitted
            calibration, ``RUN/calibration.json``: :mod:`autoop.model.calibration`); the runtime's
            ``autoop.runtime.RuntimeConfig.discrete`` overrides it when set. It does not change training.
        mode_hold: the default of ``autoop.runtime.RuntimeConfig.mode_hold`` (s), an inference setting like
            ``discrete``: how long a mode is kept before a plan may switch it. It does not change training.
        blend_frames: the default of ``autoop.runtime.RuntimeConfig.blend_frames`` (frames), an inference
            setting like ``mode_hold``: over how many frames a new plan is shifted onto the last command sent.
            It does not change training.
        sampler_variance: the default of ``autoop.runtime.RuntimeConfig.sampler_variance``, an inference
            setting like ``blend_frames``: the variance of each ancestral step, ``"posterior"`` (DDPM's
            ``beta~_t``, every checkpoint before it) or ``"beta"`` (``beta_t``, larger:
            :data:`autoop.model.diffusion.SAMPLER_VARIANCES`). It does not change training.
        sampler_temperature: the default of ``autoop.runtime.RuntimeConfig.sampler_temperature``, an
            inference setting like ``sampler_variance``: the factor on every noise draw of the sampler, the
            initial one included (1: DDPM's sampler, every checkpoint before it; 0: deterministic, from zero
            noise; :func:`autoop.model.diffusion.check_temperature`). It does not change training.
        step_emphasis: how the training draws the diffusion step: ``p(t) ~ (1 - abar_t) ** step_emphasis``
            (0, the default: uniform, as the paper and every checkpoint before; at T = 8, 1 draws the two
            noisiest steps, where the x0 prediction rests on the condition alone, 1.7-1.8 times as often as
            uniform and the least noisy 0.07 times). A training setting: it gives the weights their meaning.
        step_uniform: the share of the training's step draws that stay uniform beside ``step_emphasis``:
            ``p(t) = step_uniform / T + (1 - step_uniform) (1 - abar_t) ** step_emphasis / Z`` (0, the default:
            the emphasis alone, as before the setting; 1: uniform). It keeps the low-noise steps trained
            while the noisy ones are drawn more (docs/model.md "Step emphasis with a uniform share").
        prior_step: an inference default: None (the default, every checkpoint before it) samples from noise
            at step T-1; a step k in 0..T-1 starts the sampler at step k from the x0 of a deterministic
            prior model (``RUN/prior/``, a ``transformer`` checkpoint) noised to that step,
            ``x_k = sqrt(abar_k) x0_prior + sqrt(1 - abar_k) z``, and denoises k .. 0 (SDEdit's start):
            the prior sets the window's coarse shape, the diffusion model its detail. The discrete heads
            stay the diffusion model's unless ``prior_heads``. docs/model.md "Prior start".
        prior_heads: an inference default, with ``prior_step``: the behavior and mode logits are the prior's
            (and the runtime's calibration its ``RUN/prior/calibration.json``), the diffusion model refining
            the continuous commands only.
        prior_channels: an inference default, with ``prior_step``: the channels (:data:`interface.CHANNEL_NAMES`)
            sent as the prior predicts them, unrefined (e.g. the locomotion channels ``walk.*``: the facing
            of a deterministic model, the diffusion model's texture on the others); empty: none.
        channel_weights: a training setting: weight of each named channel (:data:`interface.CHANNEL_NAMES`) in
            the continuous loss (x0 MSE, or the baseline's output MSE), the others 1, all divided by their
            mean so the loss keeps its scale (:meth:`loss_channel_weights`). Empty (the default, every
            checkpoint before it): the plain MSE, where each normalized channel weighs the same, the six
            small postural channels together six times the yaw rate. docs/model.md "Channel weights".
        history_tokens: how the past M frames enter the sequence (docs/model.md "Network"). ``"single"``
            (default): the human history and the past commands are each flattened and encoded by their own
            MLP into ONE token (31 tokens in all at N = 25: about half the attention and feed-forward work
            of ``"frame"``). ``"frame"``: one token per past frame and group, ``Linear`` per frame plus
            sinusoidal positions (59 tokens at N = 25).
        operators: the operator ids the model is conditioned on (empty, the default: not conditioned). An
            operator's learned embedding is added to the mood token (no token is added: the sequence and
            the inference path stay as they are); index 0 of that table is "any operator", what the model
            is given when no operator is named. Set from the training episodes' ``operator`` by the
            trainer (``TrainConfig.condition_on_operator``), not by hand.
        operator_drop: per-window probability, in training, of giving the model "any operator" instead of
            the window's own, so that a conditioned model also runs unconditioned (on a new operator).
        heads_context: what the condition tokens (mood, history) and the two query tokens attend to in the
            encoder. ``"all"`` (the default, the paper's single sequence): every token, so the behavior and
            mode heads also read the noisy future ``x_t`` and the diffusion step. ``"condition"``: only each
            other (an attention mask), so the heads read the history and the mood alone, the information
            the deterministic baseline's heads have, at every diffusion step alike; the output tokens
            still attend to every token. Against the diffusion model's under-walking (docs/model.md
            "Heads that read the history alone").
    """

    latent_dim: int = 128
    ff_dim: int = 256
    num_heads: int = 2
    num_layers: int = 2
    dropout: float = 0.1
    past_frames: int = 15
    future_frames: int = 25
    diffusion: bool = True
    diffusion_steps: int = 8
    variant: str = "ours"
    use_human: bool = True
    use_commands: bool = True
    pe_dropout: float = 0.0
    cond_mask_prob: float = 0.5
    guidance: float = 1.0
    residual: bool = False
    lambda_behavior: float = 1.0
    lambda_mode: float = 1.0
    history_tokens: str = "single"
    mode_switch_weight: float = 1.0
    discrete: str = "argmax"
    operators: tuple[str, ...] = ()
    operator_drop: float = 0.2
    mode_hold: float = 0.0
    heads_context: str = "all"
    blend_frames: int = 0
    sampler_variance: str = "posterior"
    sampler_temperature: float = 1.0
    step_emphasis: float = 0.0
    step_uniform: float = 0.0
    prior_step: int | None = None
    prior_heads: bool = False
    prior_channels: tuple[str, ...] = ()
    channel_weights: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("operators", "prior_channels"):
            if isinstance(getattr(self, name), list):  # from JSON
                object.__setattr__(self, name, tuple(getattr(self, name)))
        cw = self.channel_weights
        if not isinstance(cw, Mapping) or not all(c in CHANNEL_NAMES for c in cw):
            raise ValueError(f"model config channel_weights: expected an object of channel names of "
                             f"{', '.join(CHANNEL_NAMES)} to weights, got {cw!r}")
        for c, v in cw.items():
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"model config channel_weights[{c!r}]: expected a positive number, got {v!r}")
        object.__setattr__(self, "channel_weights", {c: float(cw[c]) for c in CHANNEL_NAMES if c in cw})
        ops = self.operators
        if not isinstance(ops, tuple) or not all(isinstance(o, str) and o for o in ops) or len(set(ops)) != len(ops):
            raise ValueError(f"model config operators: expected distinct non-empty operator ids, got {ops!r}")
        for name in ("latent_dim", "ff_dim", "num_heads", "num_layers", "past_frames", "future_frames",
                     "diffusion_steps"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ValueError(f"model config {name}: expected a positive integer, got {v!r}")
        if self.latent_dim % self.num_heads:
            raise ValueError(f"model config: latent_dim {self.latent_dim} is not divisible by "
                             f"num_heads {self.num_heads}")
        if self.latent_dim % 2:
            raise ValueError(f"model config latent_dim: must be even (sinusoidal encodings), got {self.latent_dim}")
        if self.residual and not self.use_commands:
            raise ValueError("model config residual: needs the past commands (use_commands) to add back")
        for name in ("diffusion", "use_human", "use_commands", "residual", "prior_heads"):
            if not isinstance(getattr(self, name), bool):
                raise ValueError(f"model config {name}: expected true/false, got {getattr(self, name)!r}")  # noqa: TRY004
        for name in ("dropout", "pe_dropout", "cond_mask_prob", "operator_drop", "step_uniform"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not 0.0 <= v <= 1.0:
                raise ValueError(f"model config {name}: expected a probability in [0, 1], got {v!r}")
        for name in ("guidance", "lambda_behavior", "lambda_mode"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not v >= 0.0:
                raise ValueError(f"model config {name}: expected a non-negative number, got {v!r}")
        v = self.mode_hold
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v >= 0.0):
            raise ValueError(f"model config mode_hold: expected >= 0 seconds, got {v!r}")
        check_frame_count(self.blend_frames, "model config blend_frames")
        v = self.mode_switch_weight
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0.0):
            raise ValueError(f"model config mode_switch_weight: expected a positive number, got {v!r}")
        check_variance(self.sampler_variance, "model config sampler_variance")
        check_temperature(self.sampler_temperature, "model config sampler_temperature")
        v = self.step_emphasis
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and 0.0 <= v <= 8.0):
            raise ValueError(f"model config step_emphasis: expected a number in [0, 8], got {v!r}")
        v = self.prior_step
        if v is not None:
            if isinstance(v, bool) or not isinstance(v, int) or not 0 <= v < self.diffusion_steps:
                raise ValueError(f"model config prior_step: expected a diffusion step 0..{self.diffusion_steps - 1} "
                                 f"or null, got {v!r}")
            if not self.diffusion:
                raise ValueError("model config prior_step: only a diffusion model starts its sampler from a prior")
        if self.prior_heads is True and self.prior_step is None:
            raise ValueError("model config prior_heads: needs a prior (prior_step)")
        pc = self.prior_channels
        if not isinstance(pc, tuple) or len(set(pc)) != len(pc) or not all(c in CHANNEL_NAMES for c in pc):
            raise ValueError(f"model config prior_channels: expected distinct channel names of "
                             f"{', '.join(CHANNEL_NAMES)}, got {pc!r}")
        if pc and self.prior_step is None:
            raise ValueError("model config prior_channels: needs a prior (prior_step)")
        if self.discrete not in DISCRETE:
            raise ValueError(f"model config discrete: expected one of {', '.join(DISCRETE)}, got {self.discrete!r}")
        if self.variant not in VARIANTS:
            raise UnknownNameError("variant", self.variant, VARIANTS, "model config")
        if self.heads_context not in HEADS_CONTEXT:
            raise ValueError(f"model config heads_context: expected one of {', '.join(HEADS_CONTEXT)}, "
                             f"got {self.heads_context!r}")
        if self.history_tokens not in HISTORY_TOKENS:
            raise ValueError(f"model config history_tokens: expected one of {', '.join(HISTORY_TOKENS)}, "
                             f"got {self.history_tokens!r}")

    @property
    def history_length(self) -> int:
        """Tokens per history group (human, past commands): 1 (``single``) or M (``frame``)."""
        return 1 if self.history_tokens == "single" else self.past_frames

    @property
    def sequence_length(self) -> int:
        """Tokens in the encoder's sequence: step, mood, 2 history groups, 2 queries, N outputs."""
        return int(self.diffusion) + 1 + 2 * self.history_length + 2 + self.future_frames

    def operator_index(self, operator: str | None) -> int:
        """The row of ``operator`` in the operator table (0: None, "any operator"); UnknownNameError for an
        id the model was not conditioned on, ValueError for a model not conditioned on operators."""
        if operator is None:
            return 0
        if not self.operators:
            raise ValueError(f"operator {operator!r}: this model is not conditioned on operators (trained without "
                             "condition_on_operator); leave the operator out")
        if operator not in self.operators:
            raise UnknownNameError("operator", operator, self.operators, "model")
        return self.operators.index(operator) + 1

    @property
    def guided(self) -> bool:
        """Whether guidance on past commands applies (diffusion with past commands as a condition)."""
        return self.diffusion and self.use_commands

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict of every field."""
        d = asdict(self)
        d["operators"] = list(self.operators)
        d["prior_channels"] = list(self.prior_channels)
        d["channel_weights"] = dict(self.channel_weights)
        return d

    def loss_channel_weights(self) -> tuple[float, ...]:
        """Per channel (:data:`interface.CHANNEL_NAMES` order) weight of the continuous loss: ``channel_weights``
        with 1 for the channels it leaves out, divided by their mean (the loss keeps its scale: with no
        weights, every channel 1, the plain MSE)."""
        w = [self.channel_weights.get(c, 1.0) for c in CHANNEL_NAMES]
        mean = sum(w) / len(w)
        return tuple(v / mean for v in w)

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> ModelConfig:
        """Inverse of :meth:`to_dict`; raises ValueError naming missing or unknown keys (keys of
        :data:`ADDED_LATER` take their old behavior's value when absent: older checkpoints still load)."""
        if not isinstance(d, Mapping):
            raise ValueError(f"model config: expected a JSON object, got {type(d).__name__}")  # noqa: TRY004
        names = [f.name for f in fields(cls)]
        d = {**ADDED_LATER, **d}
        missing = [n for n in names if n not in d]
        unknown = sorted(str(k) for k in d if k not in names)
        if missing or unknown:
            parts = []
            if missing:
                parts.append(f"missing key(s) {', '.join(missing)}")
            if unknown:
                parts.append(f"unknown key(s) {', '.join(unknown)}")
            raise ValueError(f"model config: {'; '.join(parts)}")
        return cls(**{n: d[n] for n in names})


def _preset(name: str) -> ModelConfig:
    if name == "default":
        return ModelConfig()
    if name == "tiny":
        return ModelConfig(latent_dim=32, ff_dim=64, num_layers=1, dropout=0.0)
    raise UnknownNameError("model preset", name, PRESETS)


def model_config(preset: str = "default", variant: str = "ours") -> ModelConfig:
    """The config of size ``preset`` (:data:`PRESETS`) for ``variant`` (:data:`VARIANTS`).

    Raises :class:`interface.UnknownNameError` (a LookupError) listing the valid names.
    """
    base = _preset(preset)
    if variant not in VARIANTS:
        raise UnknownNameError("variant", variant, VARIANTS)
    changes: dict[str, Any] = {
        "ours": {},
        "transformer": {"diffusion": False, "cond_mask_prob": 0.0, "guidance": 1.0},
        "w_dropout": {"pe_dropout": 0.1},
        "wo_human": {"use_human": False},
        "wo_commands": {"use_commands": False, "cond_mask_prob": 0.0, "guidance": 1.0, "residual": False},
        "ours50": {"future_frames": 50},
        "ours75": {"future_frames": 75},
    }[variant]
    return replace(base, variant=variant, **changes)
