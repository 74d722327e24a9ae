"""The command model: network + diffusion + normalization + class weights (docs/model.md).

Callers work in raw units (the recording's units: metres, quaternion components, normalized gamepad
channels); the model normalizes inside and returns raw, unclamped commands.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from autoop.model.calibration import HeadCalibration
from autoop.model.config import ModelConfig
from autoop.model.diffusion import Diffusion, _randn, check_temperature
from autoop.model.fused import fused_sample
from autoop.model.network import HUMAN_FEATURES, NUM_MODES, PAST_FEATURES, CommandNetwork
from autoop.model.normalization import Normalizer
from interface.behaviors import NUM_BEHAVIOR_CLASSES
from interface.channels import CHANNEL_NAMES, NUM_CHANNELS
from interface.modes import MODES
from interface.moods import MOODS

#: Keys of a training batch.
BATCH_KEYS: tuple[str, ...] = ("human", "past", "future", "behavior", "mode", "mood")


@dataclass(frozen=True)
class Prediction:
    """One prediction window per sample.

    Attributes:
        commands: ``(B, N, 10)`` float32 continuous channels, raw units, not clamped.
        behavior_logits: ``(B, 16)``; classes the mood does not use are ``-inf``.
        mode_logits: ``(B, 2)`` in :data:`interface.MODES` order.
    """

    commands: Tensor
    behavior_logits: Tensor
    mode_logits: Tensor


def continuous_target(future: Any, past: Any, config: ModelConfig) -> Any:
    """What the continuous head learns for raw ``future (..., N, 10)`` given raw ``past (..., M, 11)``: the
    future commands, or with ``config.residual`` their difference to the last past command (numpy or torch)."""
    if not config.residual:
        return future
    return future - past[..., -1:, :NUM_CHANNELS]


def _weights(w: Tensor, n: int, name: str) -> Tensor:
    w = torch.as_tensor(w, dtype=torch.float32).detach().clone()
    if w.shape != (n,):
        raise ValueError(f"{name}: expected shape ({n},), got {tuple(w.shape)}")
    if not torch.isfinite(w).all() or (w < 0).any():
        raise ValueError(f"{name}: weights must be finite and non-negative")
    return w


class CommandModel(nn.Module):
    """Predicts N future operator commands, a behavior event and a mode from the past M frames.

    Args:
        config: the model configuration.
        normalizer: statistics of the training windows (raw <-> normalized units).
        behavior_weights: ``(16,)`` cross-entropy class weights of the behavior head.
        mode_weights: ``(2,)`` cross-entropy class weights of the mode head.
    """

    def __init__(self, config: ModelConfig, normalizer: Normalizer, behavior_weights: Tensor,
                 mode_weights: Tensor) -> None:
        super().__init__()
        if not isinstance(config, ModelConfig):
            raise TypeError(f"config: expected a ModelConfig, got {type(config).__name__}")
        if not isinstance(normalizer, Normalizer):
            raise TypeError(f"normalizer: expected a Normalizer, got {type(normalizer).__name__}")
        self.config = config
        self.normalizer = normalizer
        self.network = CommandNetwork(config)
        self.diffusion = (Diffusion(config.diffusion_steps, config.step_emphasis, config.step_uniform)
                          if config.diffusion else None)
        self.register_buffer("behavior_weights", _weights(behavior_weights, NUM_BEHAVIOR_CLASSES,
                                                          "behavior_weights"), persistent=False)
        self.register_buffer("mode_weights", _weights(mode_weights, NUM_MODES, "mode_weights"),
                             persistent=False)
        # per-channel weights of the continuous loss (ModelConfig.loss_channel_weights); None: the plain MSE
        self.register_buffer("channel_weights", torch.tensor(config.loss_channel_weights(), dtype=torch.float32)
                             if config.channel_weights else None, persistent=False)
        #: Use :mod:`autoop.model.fused` in eval-mode sampling (False: the plain encoder; same results).
        self.fused_inference = True
        #: The discrete heads' fitted calibration (:mod:`autoop.model.calibration`; ``RUN/calibration.json``,
        #: set by :func:`~autoop.model.load_checkpoint`), None if the checkpoint has none.
        self.calibration: HeadCalibration | None = None
        #: The deterministic model whose x0 the sampler starts from at ``config.prior_step``
        #: (``RUN/prior/``, set by :func:`~autoop.model.load_checkpoint`); None without a prior.
        self.prior: CommandModel | None = None

    # ------------------------------------------------------------------------------------------ checks

    def _check_operator(self, operator: Tensor | None, b: int) -> Tensor | None:
        """``operator`` checked against the config's operator table (None stays None)."""
        if operator is None:
            return None
        if not self.config.operators:
            raise ValueError("operator: this model is not conditioned on operators (trained without "
                             "condition_on_operator)")
        if tuple(operator.shape) != (b,) or operator.dtype != torch.int64:
            raise ValueError(f"operator: expected an int64 tensor of shape ({b},), got {operator.dtype} "
                             f"{tuple(operator.shape)}")
        if b and (int(operator.min()) < 0 or int(operator.max()) > len(self.config.operators)):
            raise ValueError(f"operator: rows must lie in 0..{len(self.config.operators)} (0: any operator)")
        return operator

    def _check_inputs(self, human: Tensor, past: Tensor, mood: Tensor) -> int:
        m = self.config.past_frames
        if human.dim() != 3 or tuple(human.shape[1:]) != (m, HUMAN_FEATURES):
            raise ValueError(f"human: expected shape (B, {m}, {HUMAN_FEATURES}), got {tuple(human.shape)}")
        b = human.shape[0]
        if tuple(past.shape) != (b, m, PAST_FEATURES):
            raise ValueError(f"past: expected shape ({b}, {m}, {PAST_FEATURES}), got {tuple(past.shape)}")
        if tuple(mood.shape) != (b,) or mood.dtype != torch.int64:
            raise ValueError(f"mood: expected an int64 tensor of shape ({b},), got {mood.dtype} "
                             f"{tuple(mood.shape)}")
        if b and (int(mood.min()) < 0 or int(mood.max()) >= len(MOODS)):
            raise ValueError(f"mood: indices must lie in 0..{len(MOODS) - 1}")
        return b

    # ------------------------------------------------------------------------------------------ training

    def loss(self, batch: Mapping[str, Tensor], generator: torch.Generator | None = None) -> dict[str, Tensor]:
        """Training loss of one batch (raw units; see docs/model.md "Losses").

        Args:
            batch: ``human (B, M, 8)``, ``past (B, M, 11)``, ``future (B, N, 10)`` float; ``behavior``,
                ``mode``, ``mood`` ``(B,)`` int64.
            generator: source of the diffusion steps, noise and condition masks (None: torch's default).
                Dropout layers draw from torch's default generator.

        Returns:
            ``total``, ``continuous`` (x0 MSE, or the baseline's output MSE), ``behavior`` and ``mode``
            (weighted cross-entropies), each a scalar tensor. Condition masking (probability
            ``cond_mask_prob``) is applied only in training mode.
        """
        missing = [k for k in BATCH_KEYS if k not in batch]
        if missing:
            raise KeyError(f"batch: missing key(s) {', '.join(missing)}")
        cfg = self.config
        dtype = torch.float32
        b = self._check_inputs(batch["human"], batch["past"], batch["mood"])
        future, behavior, mode, mood = batch["future"], batch["behavior"], batch["mode"], batch["mood"]
        if tuple(future.shape) != (b, cfg.future_frames, NUM_CHANNELS):
            raise ValueError(f"future: expected shape ({b}, {cfg.future_frames}, {NUM_CHANNELS}), "
                             f"got {tuple(future.shape)}")
        for name, v in (("behavior", behavior), ("mode", mode)):
            if tuple(v.shape) != (b,) or v.dtype != torch.int64:
                raise ValueError(f"{name}: expected an int64 tensor of shape ({b},), got {v.dtype} {tuple(v.shape)}")
        if not self.network.mood_mask[mood, behavior].all():
            bad = int(torch.nonzero(~self.network.mood_mask[mood, behavior])[0, 0])
            raise ValueError(f"batch sample {bad}: behavior class {int(behavior[bad])} is not used by mood "
                             f"{MOODS[int(mood[bad])]!r} (interface.mood_behavior_mask)")
        human = self.normalizer.normalize_human(batch["human"].to(dtype))
        past = self.normalizer.normalize_past(batch["past"].to(dtype))
        x0 = self.normalizer.normalize_future(continuous_target(future.to(dtype), batch["past"].to(dtype), cfg))

        drop = None
        if self.training and cfg.guided and cfg.cond_mask_prob > 0:
            gdev = generator.device if generator is not None else x0.device
            drop = (torch.rand(b, generator=generator, device=gdev) < cfg.cond_mask_prob).to(x0.device)
        operator = self._check_operator(batch.get("operator"), b) if cfg.operators else None
        if operator is not None and self.training and cfg.operator_drop > 0:
            gdev = generator.device if generator is not None else x0.device
            keep = (torch.rand(b, generator=generator, device=gdev) >= cfg.operator_drop).to(operator.device)
            operator = operator * keep
        if self.diffusion is not None:
            t = self.diffusion.sample_t(b, generator, x0.device)
            x_t = self.diffusion.q_sample(x0, t, _randn(tuple(x0.shape), generator, x0))
            out = self.network(x_t, t, human, past, mood, drop, operator)
        else:
            out = self.network(None, None, human, past, mood, None, operator)
        if self.channel_weights is not None:
            continuous = ((out.x0 - x0).square() * self.channel_weights).mean()
        else:
            continuous = F.mse_loss(out.x0, x0)
        behavior_loss = F.cross_entropy(out.behavior_logits, behavior, weight=self.behavior_weights)
        mode_loss = self._mode_loss(out.mode_logits, mode, batch["past"])
        total = continuous + cfg.lambda_behavior * behavior_loss + cfg.lambda_mode * mode_loss
        return {"total": total, "continuous": continuous, "behavior": behavior_loss, "mode": mode_loss}

    def _mode_loss(self, logits: Tensor, mode: Tensor, past: Tensor) -> Tensor:
        """Class-weighted mode cross-entropy; windows whose mode differs from the last past frame's weigh
        ``mode_switch_weight`` times more (the weighted mean, as ``F.cross_entropy`` with class weights)."""
        s = self.config.mode_switch_weight
        if s == 1.0:
            return F.cross_entropy(logits, mode, weight=self.mode_weights)
        past_mode = torch.where(past[:, -1, NUM_CHANNELS] > 0.5, MODES.index("walk"), MODES.index("stand"))
        w = self.mode_weights[mode] * torch.where(mode != past_mode.to(mode.device), s, 1.0)
        return (w * F.cross_entropy(logits, mode, reduction="none")).sum() / w.sum()

    # ------------------------------------------------------------------------------------------ inference

    def _noise(self, shape: tuple[int, ...], like: Tensor,
               generator: torch.Generator | Sequence[torch.Generator] | None) -> list[Tensor]:
        """The sampler's noise: from one generator, or one generator per sample, each drawing exactly what
        it would draw for that sample alone (so a batch of predictions equals the predictions one by one)."""
        assert self.diffusion is not None
        if generator is None or isinstance(generator, torch.Generator):
            return self.diffusion.draw_noise(shape, like, generator)
        gens = list(generator)
        if len(gens) != shape[0] or not all(isinstance(g, torch.Generator) for g in gens):
            raise ValueError(f"generator: expected one torch.Generator per sample ({shape[0]}), got {len(gens)} "
                             f"item(s)")
        per = [self.diffusion.draw_noise((1, *shape[1:]), like, g) for g in gens]
        return [torch.cat([p[t] for p in per]) for t in range(self.diffusion.steps)]

    def _prior_start(self, human: Tensor, past: Tensor, mood: Tensor, op: Tensor | None, noise: list[Tensor],
                     coefficients: tuple[list[float], list[float], list[float]]
                     ) -> tuple[list[Tensor], tuple[list[float], list[float], list[float]], Prediction]:
        """The sampler's start at ``k = config.prior_step`` (docs/model.md "Prior start"): the prior's x0 noised
        to step k with the first noise draw, ``x_k = sqrt(abar_k) x0_prior + sqrt(1 - abar_k) noise[0]``,
        then the draws of steps k .. 1; the coefficients of steps 0 .. k; the prior's prediction."""
        assert self.diffusion is not None and self.config.prior_step is not None
        if self.prior is None:
            raise ValueError(f"this model's sampler starts from a prior at step {self.config.prior_step}, but none "
                             "is loaded (RUN/prior/: load the checkpoint with load_checkpoint)")
        k = self.config.prior_step
        pred = self.prior.predict(human, past, mood, operator=op if self.prior.config.operators else None)
        commands = pred.commands.to(noise[0].dtype)
        x0 = self.normalizer.normalize_future(continuous_target(commands, past.to(commands.dtype), self.config))
        t = torch.full((x0.shape[0],), k, dtype=torch.int64, device=x0.device)
        x_k = self.diffusion.q_sample(x0, t, noise[0])
        return [x_k, *noise[1:k + 1]], tuple(c[:k + 1] for c in coefficients), pred  # type: ignore[return-value]

    def _plain_sample(self, cond: Tensor, b: int, guided: bool, w: float, noise: list[Tensor],
                      variance: str = "posterior", start: int | None = None) -> tuple[Tensor, Tensor]:
        """The sampler on the plain ``nn.TransformerEncoder`` (training mode, and the reference of the fused
        path): ``x0 (B, N, 10)`` normalized and the conditional query tokens ``(B, 2, d)`` of the last step.
        ``start``: the first step (None: T-1), ``noise[0]`` being ``x_start``."""
        net = self.network
        rows, d = cond.shape[0], self.config.latent_dim
        steps = net.step_tokens()
        last: dict[str, Tensor] = {}

        def denoise(x_t: Tensor, t: int) -> Tensor:
            x_in = torch.cat([x_t, x_t]) if guided else x_t
            out, queries = net.run(cond, net.output_tokens(x_in, rows), steps[t].expand(rows, 1, d))
            if t == 0:
                last["queries"] = queries[:b]
            return torch.lerp(out[b:], out[:b], w) if guided else out

        x0 = self.diffusion.sample(denoise, tuple(noise[0].shape), noise[0], noise=noise, variance=variance,
                                   start=start)
        return x0, last["queries"]

    @torch.inference_mode()
    def predict(self, human: Tensor, past: Tensor, mood: Tensor,
                generator: torch.Generator | Sequence[torch.Generator] | None = None,
                guidance: float | None = None, operator: Tensor | None = None,
                variance: str | None = None, temperature: float | None = None) -> Prediction:
        """Sample one window per sample (put the model in eval mode first for dropout-free results).

        Args:
            human: ``(B, M, 8)`` raw past human poses in the heading frame + tracked flag.
            past: ``(B, M, 11)`` raw past commands + mode flag (walk = 1).
            mood: ``(B,)`` int64 mood indices.
            generator: the source of the sampler's noise (None: torch's default generator), or one generator
                per sample: sample ``i`` is then what a batch of one would give with ``generator[i]``.
            guidance: guidance weight ``w`` (None: ``config.guidance``); ``w = 1`` runs one pass per step,
                otherwise the conditional and unconditional passes run in one batch of 2B. Ignored by
                the baseline and by ``wo_commands`` (no command condition to guide on).
            operator: ``(B,)`` int64 rows of the operator table (``config.operator_index``; 0: any operator),
                for a model conditioned on operators; None: any operator.
            variance: the sampler's step variance, one of :data:`~autoop.model.diffusion.SAMPLER_VARIANCES`
                (None: ``config.sampler_variance``). Ignored by the baseline.
            temperature: the factor on every noise draw of the sampler, the initial one included
                (None: ``config.sampler_temperature``; 0: deterministic). Ignored by the baseline.

        Returns:
            :class:`Prediction` with raw, unclamped commands and the masked behavior logits and the mode
            logits of the conditional pass at the last denoising step.
        """
        b = self._check_inputs(human, past, mood)
        op = self._check_operator(operator, b)
        net, cfg = self.network, self.config
        prior: Prediction | None = None
        h = self.normalizer.normalize_human(human.to(torch.float32))
        p = self.normalizer.normalize_past(past.to(torch.float32))
        if self.diffusion is None:
            x0, queries = net.run(net.condition_tokens(h, p, mood, None, op), net.output_tokens(None, b), None)
        else:
            w = cfg.guidance if guidance is None else float(guidance)
            guided = cfg.guided and w != 1.0
            if guided:
                drop = torch.zeros(2 * b, dtype=torch.bool, device=h.device)
                drop[b:] = True
                cond = net.condition_tokens(torch.cat([h, h]), torch.cat([p, p]), torch.cat([mood, mood]), drop,
                                            None if op is None else torch.cat([op, op]))
            else:
                cond = net.condition_tokens(h, p, mood, None, op)
            var = cfg.sampler_variance if variance is None else variance
            coefficients = self.diffusion.sampler_coefficients(var)  # refuses an unknown variance
            tau = cfg.sampler_temperature if temperature is None else check_temperature(temperature)
            noise = self._noise((b, cfg.future_frames, NUM_CHANNELS), h, generator)
            if tau != 1.0:  # the generators draw the same numbers whatever the temperature
                noise = [z.mul_(tau) for z in noise]
            if cfg.prior_step is not None:
                noise, coefficients, prior = self._prior_start(human, past, mood, op, noise, coefficients)
            if self.training or not self.fused_inference:  # the fused path assumes eval mode (no dropout)
                x0, queries = self._plain_sample(cond, b, guided, w, noise, var, len(noise) - 1)
            else:
                x0, queries = fused_sample(net, cond, b, guided, w, noise, coefficients)
        behavior, mode = net.classify(queries, mood)
        commands = self.normalizer.denormalize_future(x0)
        if cfg.residual:
            commands = commands + past[:, -1:, :NUM_CHANNELS].to(commands.dtype)
        if prior is not None:  # what the prior start takes from the prior as it is (raw units)
            if cfg.prior_heads:
                behavior, mode = prior.behavior_logits, prior.mode_logits
            if cfg.prior_channels:
                keep = [CHANNEL_NAMES.index(c) for c in cfg.prior_channels]
                commands[..., keep] = prior.commands[..., keep].to(commands.dtype)
        return Prediction(commands, behavior, mode)
