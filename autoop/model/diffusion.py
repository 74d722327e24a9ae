"""Gaussian diffusion with x0 prediction (docs/model.md "Diffusion"): cosine schedule, forward noising,
the DDPM posterior step and the ancestral sampler.

Step indices run ``t = 0 .. T-1``: ``t = T-1`` is the noisiest, the sampler goes from ``T-1`` down to 0 and
the step at ``t = 0`` returns the posterior mean (no noise), which is the x0 prediction itself.
All tensors are in the model's normalized units.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import torch
from torch import Tensor

#: Offset ``s`` of the cosine schedule (Nichol & Dhariwal 2021).
COSINE_S: float = 0.008
#: Largest beta.
MAX_BETA: float = 0.999
#: The variance of each ancestral step (DDPM's two choices, Ho et al. 2020, Sec. 3.2), docs/model.md
#: "Sampler variance": ``"posterior"``, ``beta~_t = beta_t (1 - abar_{t-1}) / (1 - abar_t)``, the variance of
#: ``q(x_{t-1} | x_t, x0)`` (the default: every checkpoint so far); ``"beta"``, ``beta_t``, the larger one. With
#: few steps the posterior's leaves out the uncertainty of the x0 prediction itself and the samples come out
#: smoother than the data; ``beta`` puts part of it back.
SAMPLER_VARIANCES: tuple[str, ...] = ("posterior", "beta")


#: The largest sampler temperature accepted (:func:`check_temperature`).
MAX_TEMPERATURE: float = 2.0


def check_temperature(value: float, where: str = "sampler temperature") -> float:
    """``value`` as a float if it is a sampler temperature in ``[0, MAX_TEMPERATURE]``, else a ValueError
    naming ``where`` the value came from. The temperature scales every noise draw of the sampler, the
    initial ``x_{T-1}`` included (docs/model.md "Sampler temperature"): 1 is DDPM's sampler, 0 a
    deterministic one from ``x_{T-1} = 0``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (
            math.isfinite(value) and 0.0 <= value <= MAX_TEMPERATURE):
        raise ValueError(f"{where}: expected a number in [0, {MAX_TEMPERATURE:g}], got {value!r}")
    return float(value)


def check_variance(variance: str, where: str = "sampler variance") -> str:
    """``variance`` if it is one of :data:`SAMPLER_VARIANCES`, else a ValueError naming them and ``where``
    the value came from (``"model config sampler_variance"``...)."""
    if variance not in SAMPLER_VARIANCES:
        raise ValueError(f"{where}: expected one of {', '.join(SAMPLER_VARIANCES)}, got {variance!r}")
    return variance


def cosine_betas(steps: int, s: float = COSINE_S, max_beta: float = MAX_BETA) -> Tensor:
    """``(steps,)`` float64 betas of the cosine schedule, ``alpha_bar(u) = cos((u + s) / (1 + s) * pi/2)^2``."""
    if steps < 1:
        raise ValueError(f"diffusion steps must be >= 1, got {steps}")

    def alpha_bar(u: float) -> float:
        return math.cos((u + s) / (1 + s) * math.pi / 2) ** 2

    betas = [min(1 - alpha_bar((i + 1) / steps) / alpha_bar(i / steps), max_beta) for i in range(steps)]
    return torch.tensor(betas, dtype=torch.float64)


def _randn(shape: tuple[int, ...], generator: torch.Generator | None, like: Tensor) -> Tensor:
    """Standard normal noise drawn from ``generator`` (on its own device), returned on ``like``'s device."""
    if generator is None:
        return torch.randn(shape, dtype=like.dtype, device=like.device)
    noise = torch.randn(shape, generator=generator, dtype=like.dtype, device=generator.device)
    return noise if noise.device == like.device else noise.to(like.device)


class Diffusion(torch.nn.Module):
    """Schedule constants as (non-persistent) buffers, plus python floats for the sampler's hot loop."""

    def __init__(self, steps: int, step_emphasis: float = 0.0, step_uniform: float = 0.0) -> None:
        super().__init__()
        if isinstance(step_emphasis, bool) or not (math.isfinite(step_emphasis) and step_emphasis >= 0.0):
            raise ValueError(f"diffusion step_emphasis: expected a number >= 0, got {step_emphasis!r}")
        if isinstance(step_uniform, bool) or not (math.isfinite(step_uniform) and 0.0 <= step_uniform <= 1.0):
            raise ValueError(f"diffusion step_uniform: expected a share in [0, 1], got {step_uniform!r}")
        self.steps = steps
        self.step_emphasis = float(step_emphasis)
        self.step_uniform = float(step_uniform)
        betas = cosine_betas(steps)
        alphas = 1.0 - betas
        abar = torch.cumprod(alphas, dim=0)
        abar_prev = torch.cat([torch.ones(1, dtype=torch.float64), abar[:-1]])
        var = betas * (1.0 - abar_prev) / (1.0 - abar)
        coef_x0 = betas * abar_prev.sqrt() / (1.0 - abar)
        coef_xt = (1.0 - abar_prev) * alphas.sqrt() / (1.0 - abar)
        for name, value in (("betas", betas), ("alphas_cumprod", abar), ("sqrt_abar", abar.sqrt()),
                            ("sqrt_one_minus_abar", (1.0 - abar).sqrt()), ("posterior_variance", var)):
            self.register_buffer(name, value.float(), persistent=False)
        # the training's step distribution: a share step_uniform uniform, the rest p(t) ~ (1 - abar_t) ** step_emphasis
        weight = (1.0 - abar) ** self.step_emphasis
        probs = self.step_uniform / steps + (1.0 - self.step_uniform) * weight / weight.sum()
        self.register_buffer("step_probs", probs.float(), persistent=False)
        # Python floats: the sampler indexes them without tensor ops.
        self._coef_x0 = [float(v) for v in coef_x0]
        self._coef_xt = [float(v) for v in coef_xt]
        # per sampler variance; the last step returns the posterior mean (no noise) under either
        self._sigma = {"posterior": [0.0] + [float(v) for v in var.sqrt()[1:]],
                       "beta": [0.0] + [float(v) for v in betas.sqrt()[1:]]}

    def q_sample(self, x0: Tensor, t: Tensor, noise: Tensor) -> Tensor:
        """Forward noising ``x_t = sqrt(abar_t) x0 + sqrt(1 - abar_t) noise``; ``x0 (B, ...)``, ``t (B,)`` int64."""
        shape = (-1,) + (1,) * (x0.dim() - 1)
        return self.sqrt_abar[t].view(shape) * x0 + self.sqrt_one_minus_abar[t].view(shape) * noise

    def sample_t(self, batch: int, generator: torch.Generator | None, device: torch.device) -> Tensor:
        """``(batch,)`` int64 training steps over ``0 .. T-1``: uniform (``step_emphasis`` 0 or ``step_uniform``
        1; every checkpoint before the setting, drawn as they were), else from :attr:`step_probs`,
        ``step_uniform / T + (1 - step_uniform) (1 - abar_t) ** step_emphasis / Z``: more of the noisy
        steps, where the prediction rests on the condition alone (docs/model.md "Step emphasis")."""
        gdev = generator.device if generator is not None else device
        if self.step_emphasis == 0.0 or self.step_uniform == 1.0:
            t = torch.randint(0, self.steps, (batch,), generator=generator, device=gdev)
        else:
            t = torch.multinomial(self.step_probs.to(gdev), batch, replacement=True, generator=generator)
        return t.to(device)

    def posterior_step(self, x0_hat: Tensor, x_t: Tensor, t: int, generator: torch.Generator | None = None,
                       noise: Tensor | None = None, variance: str = "posterior") -> Tensor:
        """One ancestral step ``x_{t-1} ~ q(x_{t-1} | x_t, x0_hat)``; at ``t = 0`` the mean, without noise.
        ``noise``: the standard normal draw to use (None: drawn from ``generator``); ``variance``: one of
        :data:`SAMPLER_VARIANCES`."""
        mean = (x0_hat * self._coef_x0[t]).add_(x_t, alpha=self._coef_xt[t])
        if t == 0:
            return mean
        if noise is None:
            noise = _randn(tuple(x_t.shape), generator, x_t)
        return mean.add_(noise, alpha=self._sigma[check_variance(variance)][t])

    def sampler_coefficients(self, variance: str = "posterior") -> tuple[list[float], list[float], list[float]]:
        """The posterior step's ``(coef_x0, coef_xt, sigma)`` per step ``t`` (python floats, ``sigma[0] = 0``):
        ``x_{t-1} = coef_x0[t] x0_hat + coef_xt[t] x_t + sigma[t] noise`` (:meth:`posterior_step`), ``sigma``
        of ``variance`` (:data:`SAMPLER_VARIANCES`)."""
        return list(self._coef_x0), list(self._coef_xt), list(self._sigma[check_variance(variance)])

    def draw_noise(self, shape: tuple[int, ...], like: Tensor, generator: torch.Generator | None = None
                   ) -> list[Tensor]:
        """The ``T`` noise tensors :meth:`sample` draws, in its order (``x_{T-1}``, then one per step
        ``t = T-1 .. 1``): a sampler that takes them gives the same result from the same generator."""
        return [_randn(shape, generator, like) for _ in range(self.steps)]

    def sample(self, denoise: Callable[[Tensor, int], Tensor], shape: tuple[int, ...], like: Tensor,
               generator: torch.Generator | None = None, noise: list[Tensor] | None = None,
               variance: str = "posterior", start: int | None = None) -> Tensor:
        """DDPM ancestral sampling from ``x_{T-1} ~ N(0, I)``, or from a given ``x_start``.

        Args:
            denoise: ``(x_t, t) -> x0_hat`` (guidance, if any, already combined).
            shape: shape of the sample, e.g. ``(B, N, 10)``.
            like: a tensor giving dtype and device.
            generator: the only source of randomness (None: torch's default generator).
            noise: the ``T`` draws to use instead (:meth:`draw_noise`'s order); ``generator`` is then unused.
            variance: each step's variance, one of :data:`SAMPLER_VARIANCES`.
            start: the first step k (None: T-1); ``noise`` is then ``k + 1`` tensors, ``x_k`` first, then the
                draws of steps k .. 1 (the model's prior start, docs/model.md "Prior start").

        Returns:
            the final sample (the x0 prediction of the last step), normalized units.
        """
        check_variance(variance)
        first = self.steps - 1 if start is None else int(start)
        if not 0 <= first < self.steps:
            raise ValueError(f"start: expected a step in 0..{self.steps - 1}, got {start!r}")
        if noise is None:
            if start is not None:
                raise ValueError("start: give the noise too (x_start first)")
            noise = self.draw_noise(shape, like, generator)
        if len(noise) != first + 1 or any(tuple(z.shape) != tuple(shape) for z in noise):
            raise ValueError(f"noise: expected {first + 1} tensors of shape {tuple(shape)}")
        x = noise[0]
        for j, t in enumerate(range(first, -1, -1)):
            x = self.posterior_step(denoise(x, t), x, t, noise=noise[j + 1] if t else None, variance=variance)
        return x
