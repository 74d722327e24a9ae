"""Network and sampler behavior: masking after encoding, mood masks, shapes, determinism, guidance."""

from __future__ import annotations

from dataclasses import replace

import pytest
import torch

from autoop.model.diffusion import Diffusion, cosine_betas
from interface.behaviors import NUM_BEHAVIOR_CLASSES, mood_behavior_mask
from interface.moods import MOODS
from model_factories import HISTORY_TOKENS, M, N, make_batch, make_model, one_thread  # noqa: F401


def _inputs(model, b=3, seed=0):
    batch = make_batch(seed, b)
    nz = model.normalizer
    return nz.normalize_human(batch["human"]), nz.normalize_past(batch["past"]), batch["mood"], batch


@pytest.mark.parametrize("history", HISTORY_TOKENS)
def test_masking_after_encoding_is_not_zeroing_the_raw_input(history):
    model = make_model("ours", history=history).eval()
    net = model.network
    h, p, mood, _ = _inputs(model)
    x_t = torch.randn(3, N, 10, generator=torch.Generator().manual_seed(0))
    t = torch.full((3,), 4)
    drop = torch.ones(3, dtype=torch.bool)
    with torch.no_grad():
        masked = net(x_t, t, h, p, mood, drop).x0
        masked_other_past = net(x_t, t, h, torch.randn_like(p), mood, drop).x0
        zero_raw = net(x_t, t, h, torch.zeros_like(p), mood).x0
        zero_norm = net(x_t, t, h, model.normalizer.normalize_past(torch.zeros_like(p)), mood).x0
    # the masked condition does not depend on the past commands at all...
    assert torch.equal(masked, masked_other_past)
    # ...and it is not the same thing as neutral (zero) commands, in raw or normalized units
    assert (masked - zero_raw).abs().max() > 1e-3
    assert (masked - zero_norm).abs().max() > 1e-3


@pytest.mark.parametrize("history", HISTORY_TOKENS)
def test_mask_is_per_sample_and_the_null_token_learns(history):
    model = make_model("ours", history=history)
    net = model.network
    h, p, mood, _ = _inputs(model)
    x_t, t = torch.randn(3, N, 10), torch.full((3,), 2)
    drop = torch.tensor([True, False, False])
    with torch.no_grad():
        mixed = net(x_t, t, h, p, mood, drop).x0
        none = net(x_t, t, h, p, mood).x0
        alle = net(x_t, t, h, p, mood, torch.ones(3, dtype=torch.bool)).x0
    assert torch.allclose(mixed[1:], none[1:], atol=1e-6) and torch.allclose(mixed[:1], alle[:1], atol=1e-6)
    net(x_t, t, h, p, mood, drop).x0.sum().backward()
    assert net.null_commands.grad is not None and net.null_commands.grad.abs().sum() > 0


@pytest.mark.parametrize("history", HISTORY_TOKENS)
@pytest.mark.parametrize("variant,name", [("wo_human", "human"), ("wo_commands", "past")])
def test_ablations_ignore_their_condition(variant, name, history):
    model = make_model(variant, history=history).eval()
    _, _, _, batch = _inputs(model)
    other = dict(batch)
    other[name] = torch.randn_like(batch[name])
    a = model.predict(batch["human"], batch["past"], batch["mood"], torch.Generator().manual_seed(1))
    b = model.predict(other["human"], other["past"], other["mood"], torch.Generator().manual_seed(1))
    assert torch.equal(a.commands, b.commands)


@pytest.mark.parametrize("variant", ["ours", "transformer"])
def test_mood_mask_gives_zero_probability_outside_the_mood(variant):
    model = make_model(variant).eval()
    b = len(MOODS)
    batch = make_batch(0, b)
    mood = torch.arange(b)
    pred = model.predict(batch["human"], batch["past"], mood, torch.Generator().manual_seed(0))
    probs = pred.behavior_logits.softmax(-1)
    for i, name in enumerate(MOODS):
        allowed = torch.tensor(mood_behavior_mask(name))
        assert torch.isneginf(pred.behavior_logits[i, ~allowed]).all()
        assert torch.isfinite(pred.behavior_logits[i, allowed]).all()
        assert (probs[i, ~allowed] == 0).all() and torch.isclose(probs[i].sum(), torch.tensor(1.0))


def test_loss_refuses_a_behavior_the_mood_does_not_use():
    model = make_model("ours")
    batch = make_batch(0, 4, mood=0)  # default mood: no dance (id 1)
    batch["behavior"][2] = 1
    with pytest.raises(ValueError, match=r"sample 2.*not used by mood 'default'"):
        model.loss(batch)


@pytest.mark.parametrize("variant,n", [("ours", 25), ("transformer", 25), ("ours50", 50), ("wo_commands", 25)])
def test_predict_shapes_and_dtypes(variant, n):
    model = make_model(variant).eval()
    batch = make_batch(0, 2)
    pred = model.predict(batch["human"], batch["past"], batch["mood"], torch.Generator().manual_seed(0))
    assert pred.commands.shape == (2, n, 10) and pred.commands.dtype == torch.float32
    assert pred.behavior_logits.shape == (2, NUM_BEHAVIOR_CLASSES) and pred.mode_logits.shape == (2, 2)
    assert not pred.commands.requires_grad


def test_predict_refuses_bad_shapes():
    model = make_model("ours").eval()
    batch = make_batch(0, 2)
    with pytest.raises(ValueError, match=r"human: expected shape \(B, 15, 8\)"):
        model.predict(batch["human"][:, :10], batch["past"], batch["mood"])
    with pytest.raises(ValueError, match="mood: indices"):
        model.predict(batch["human"], batch["past"], torch.tensor([0, 9]))


def test_predict_is_deterministic_given_a_seeded_generator():
    model = make_model("ours").eval()
    batch = make_batch(0, 2)
    args = (batch["human"], batch["past"], batch["mood"])
    a = model.predict(*args, generator=torch.Generator().manual_seed(7))
    b = model.predict(*args, generator=torch.Generator().manual_seed(7))
    c = model.predict(*args, generator=torch.Generator().manual_seed(8))
    assert torch.equal(a.commands, b.commands) and torch.equal(a.behavior_logits, b.behavior_logits)
    assert not torch.equal(a.commands, c.commands)


def _reference_sample(model, batch, seed, w, variance="posterior", tau=1.0):
    """The sampler written out with the training forward pass: separate cond/uncond passes per step, every
    noise draw (the first included) multiplied by the temperature ``tau``."""
    net, diff = model.network, model.diffusion
    nz = model.normalizer
    h, p, mood = nz.normalize_human(batch["human"]), nz.normalize_past(batch["past"]), batch["mood"]
    b = h.shape[0]
    g = torch.Generator().manual_seed(seed)
    x = tau * torch.randn((b, N, 10), generator=g)
    with torch.no_grad():
        for t in range(diff.steps - 1, -1, -1):
            tt = torch.full((b,), t)
            cond = net(x, tt, h, p, mood)
            x0 = cond.x0
            if w != 1.0:
                unc = net(x, tt, h, p, mood, torch.ones(b, dtype=torch.bool)).x0
                x0 = unc + w * (cond.x0 - unc)
            z = tau * torch.randn((b, N, 10), generator=g) if t else None
            x = diff.posterior_step(x0, x, t, noise=z, variance=variance)
    out = nz.denormalize_future(x)
    if model.config.residual:  # the model predicts the change from the last past command
        out = out + batch["past"][:, -1:, :10]
    return out, cond.behavior_logits


@pytest.mark.parametrize("history", HISTORY_TOKENS)
@pytest.mark.parametrize("w", [1.0, 2.5])
def test_guided_sampler_matches_the_written_out_reference(w, history):
    model = make_model("ours", history=history).eval()
    batch = make_batch(3, 2)
    pred = model.predict(batch["human"], batch["past"], batch["mood"], torch.Generator().manual_seed(5), guidance=w)
    ref, logits = _reference_sample(model, batch, 5, w)
    assert torch.allclose(pred.commands, ref, atol=1e-4)
    assert torch.allclose(pred.behavior_logits, logits, atol=1e-5, equal_nan=True)


def _sampling_case(fused, *batch_shape):
    """An ``ours`` model in eval mode on the fused or plain sampler, a batch and its predict arguments."""
    model = make_model("ours").eval()
    model.fused_inference = fused
    batch = make_batch(*batch_shape)
    return model, batch, (batch["human"], batch["past"], batch["mood"])


@pytest.mark.parametrize("fused", [True, False])
def test_beta_variance_samples_match_the_reference_and_the_checkpoints_default_is_read(fused):
    model, batch, args = _sampling_case(fused, 1, 3)
    beta = model.predict(*args, torch.Generator().manual_seed(2), variance="beta")
    ref, _ = _reference_sample(model, batch, 2, 1.0, "beta")
    assert torch.allclose(beta.commands, ref, atol=1e-4)
    post = model.predict(*args, torch.Generator().manual_seed(2))
    assert not torch.allclose(post.commands, beta.commands, atol=1e-3)  # same noise, other step variances
    model.config = model.network.config = replace(model.config, sampler_variance="beta")
    stored = model.predict(*args, torch.Generator().manual_seed(2))  # the config's default, when not given
    assert torch.allclose(stored.commands, beta.commands, atol=1e-6)
    with pytest.raises(ValueError, match=r"sampler variance.*posterior, beta"):
        model.predict(*args, torch.Generator().manual_seed(2), variance="ddim")


@pytest.mark.parametrize("fused", [True, False])
def test_the_sampler_temperature_scales_every_draw_and_zero_is_deterministic(fused):
    model, batch, args = _sampling_case(fused, 2, 4)
    for tau in (0.0, 0.5):
        pred = model.predict(*args, torch.Generator().manual_seed(3), temperature=tau)
        assert torch.allclose(pred.commands, _reference_sample(model, batch, 3, 1.0, tau=tau)[0], atol=1e-4)
    # 0: the same plan from any generator; 1: the plain sampler
    a = model.predict(*args, torch.Generator().manual_seed(3), temperature=0.0).commands
    b = model.predict(*args, torch.Generator().manual_seed(9), temperature=0.0).commands
    assert torch.allclose(a, b, atol=1e-6)
    one = model.predict(*args, torch.Generator().manual_seed(3), temperature=1.0).commands
    assert torch.equal(one, model.predict(*args, torch.Generator().manual_seed(3)).commands)
    assert not torch.allclose(one, a, atol=1e-3)
    model.config = model.network.config = replace(model.config, sampler_temperature=0.0)
    assert torch.allclose(model.predict(*args, torch.Generator().manual_seed(5)).commands, a, atol=1e-6)
    for bad in (-0.1, 2.5, float("nan"), True):
        with pytest.raises(ValueError, match="sampler temperature"):
            model.predict(*args, torch.Generator().manual_seed(3), temperature=bad)


def test_the_beta_variance_is_beta_t_at_every_step_but_the_last():
    diff = Diffusion(8)
    x0, xt, z = torch.randn(2, 3), torch.randn(2, 3), torch.randn(2, 3)
    post_sigma, beta_sigma = diff.sampler_coefficients("posterior")[2], diff.sampler_coefficients("beta")[2]
    assert post_sigma[0] == beta_sigma[0] == 0.0
    for t in range(1, 8):
        assert beta_sigma[t] == pytest.approx(float(diff.betas[t].sqrt()))
        assert beta_sigma[t] > post_sigma[t] == pytest.approx(float(diff.posterior_variance[t].sqrt()))
        mean = diff.posterior_step(x0, xt, t, noise=torch.zeros(2, 3))
        assert torch.allclose(diff.posterior_step(x0, xt, t, noise=z, variance="beta"), mean + beta_sigma[t] * z)
    assert torch.equal(diff.posterior_step(x0, xt, 0, variance="beta"), diff.posterior_step(x0, xt, 0))
    with pytest.raises(ValueError, match="sampler variance"):
        diff.sampler_coefficients("upper")


@pytest.mark.parametrize("fused", [True, False])
def test_guidance_one_is_a_single_pass_and_other_weights_differ(fused, monkeypatch):
    import autoop.model.model as model_module
    from autoop.model.network import CommandNetwork

    model = make_model("ours").eval()
    model.fused_inference = fused
    batch = make_batch(0, 2)
    args = (batch["human"], batch["past"], batch["mood"])
    rows = []
    if fused:  # one call per prediction; its condition tokens hold the rows of every denoising pass
        original = model_module.fused_sample

        def recording(net, cond, *a):
            rows.append(cond.shape[0])
            return original(net, cond, *a)

        monkeypatch.setattr(model_module, "fused_sample", recording)
    else:
        original = CommandNetwork.run

        def recording(self, *a):
            out = original(self, *a)
            rows.append(out[0].shape[0])
            return out

        monkeypatch.setattr(CommandNetwork, "run", recording)
    one = model.predict(*args, generator=torch.Generator().manual_seed(0), guidance=1.0)
    calls_one = list(rows)
    rows.clear()
    two = model.predict(*args, generator=torch.Generator().manual_seed(0), guidance=2.0)
    monkeypatch.undo()
    per_prediction = 1 if fused else 8  # 8 denoising steps
    assert calls_one == [2] * per_prediction  # batch B
    assert rows == [4] * per_prediction  # conditional and unconditional halves in one batch of 2B
    assert not torch.allclose(one.commands, two.commands)
    # guidance 1 is the plain conditional sampler (no unconditional pass anywhere)
    ref, _ = _reference_sample(model, batch, 0, 1.0)
    assert torch.allclose(one.commands, ref, atol=1e-4)


@pytest.mark.parametrize("history", HISTORY_TOKENS)
@pytest.mark.parametrize("variant", ["ours", "ours50", "wo_human"])
@pytest.mark.parametrize("layers", [1, 3])
@pytest.mark.parametrize("context", ["all", "condition"])  # heads_context: "condition" adds an attention mask
def test_fused_path_matches_the_plain_encoder(variant, layers, history, context):
    model = make_model(variant, history=history, num_layers=layers, heads_context=context).eval()
    batch = make_batch(1, 3)
    args = (batch["human"], batch["past"], batch["mood"])
    results = []
    for fused in (True, False):
        model.fused_inference = fused
        results.append(model.predict(*args, generator=torch.Generator().manual_seed(4), guidance=1.7))
    a, b = results
    assert torch.allclose(a.commands, b.commands, atol=1e-4)
    assert torch.allclose(a.behavior_logits, b.behavior_logits, atol=1e-4)
    assert torch.allclose(a.mode_logits, b.mode_logits, atol=1e-4)


def test_fused_path_follows_weight_changes():
    """The fused path caches weight-derived tensors; any in-place edit or loaded state must show."""
    model = make_model("ours").eval()
    batch = make_batch(2, 1)
    args = (batch["human"], batch["past"], batch["mood"])

    def both():
        out = []
        for fused in (True, False):
            model.fused_inference = fused
            out.append(model.predict(*args, generator=torch.Generator().manual_seed(3)).commands)
        return out

    a, b = both()
    assert torch.allclose(a, b, atol=1e-4)
    state = {k: v.clone() for k, v in model.state_dict().items()}
    with torch.no_grad():
        model.network.encoder.layers[0].linear1.weight.mul_(1.5)
        model.network.command_head.bias.add_(0.3)
        model.network.step_mlp[0].bias.add_(0.2)
    c, d = both()
    assert torch.allclose(c, d, atol=1e-4) and not torch.allclose(a, c, atol=1e-3)
    model.load_state_dict(state)
    e, _ = both()
    assert torch.equal(e, a)


@pytest.mark.parametrize("variant", ["transformer", "wo_commands"])
def test_variants_without_command_condition_ignore_guidance(variant):
    model = make_model(variant).eval()
    batch = make_batch(0, 2)
    args = (batch["human"], batch["past"], batch["mood"])
    a = model.predict(*args, generator=torch.Generator().manual_seed(0), guidance=1.0)
    b = model.predict(*args, generator=torch.Generator().manual_seed(0), guidance=3.0)
    assert torch.equal(a.commands, b.commands)


@pytest.mark.parametrize("history,variant,length", [("single", "ours", 31), ("frame", "ours", 59),
                                                    ("single", "transformer", 30), ("frame", "ours50", 84)])
def test_sequence_layout(history, variant, length):
    """Step, mood, human, past, 2 queries, N outputs; the single history is one token per group."""
    model = make_model(variant, history=history).eval()
    net = model.network
    assert net.config.sequence_length == length
    assert net._query_at == length - net.config.future_frames - 2
    seen = []
    hook = net.encoder.register_forward_pre_hook(lambda mod, args: seen.append(args[0].shape[1]))
    batch = make_batch(0, 2)
    with torch.no_grad():
        net.train()  # the plain encoder path, one call
        t = torch.zeros(2, dtype=torch.int64) if net.config.diffusion else None
        x_t = torch.zeros(2, net.config.future_frames, 10) if net.config.diffusion else None
        net(x_t, t, batch["human"][..., :8], batch["past"], batch["mood"])
    hook.remove()
    assert seen == [length]
    if history == "single":  # the history MLPs see the flattened (M * features) history
        assert net.human_encoder[0].in_features == M * 8 and net.past_encoder[0].in_features == M * 11


def test_single_history_token_sees_every_past_frame():
    model = make_model("ours", history="single").eval()
    net = model.network
    h, p, mood, _ = _inputs(model)
    base = net.condition_tokens(h, p, mood)
    for name, frame in (("human", 0), ("human", M - 1), ("past", 0), ("past", M - 1)):
        h2, p2 = h.clone(), p.clone()
        (h2 if name == "human" else p2)[:, frame, 0] += 1.0
        changed = (net.condition_tokens(h2, p2, mood) - base).abs().amax(dim=(0, 2)) > 0
        assert changed.tolist() == [False, name == "human", name == "past", False, False], (name, frame)


def test_cosine_schedule_and_last_step():
    betas = cosine_betas(8)
    assert betas.shape == (8,) and (betas > 0).all() and (betas <= 0.999).all()
    assert (betas[1:] >= betas[:-1]).all()
    diff = Diffusion(8)
    assert diff.alphas_cumprod[-1] < 0.01 and diff.alphas_cumprod[0] > 0.9
    x0, xt = torch.randn(2, 3), torch.randn(2, 3)
    # at t = 0 the posterior mean is the x0 prediction itself
    assert torch.allclose(diff.posterior_step(x0, xt, 0, None), x0, atol=1e-6)
    noisy = diff.q_sample(x0, torch.tensor([0, 7]), xt)
    assert torch.allclose(noisy[0], diff.sqrt_abar[0] * x0[0] + diff.sqrt_one_minus_abar[0] * xt[0])


@pytest.mark.parametrize("w", [1.0, 1.5])
def test_scripted_sampler_is_compiled_and_matches_its_eager_source(w, monkeypatch):
    """The fused sampler runs as TorchScript in the pinned torch (a silent fall-back to eager would lose
    the latency target); the eager function, used where scripting fails, gives the same sample."""
    from autoop.model import fused

    assert isinstance(fused.sampler(), torch.jit.ScriptFunction)
    model = make_model("ours", num_layers=2).eval()
    batch = make_batch(4, 3)
    args = (batch["human"], batch["past"], batch["mood"])
    scripted = model.predict(*args, generator=torch.Generator().manual_seed(9), guidance=w)
    monkeypatch.setattr(fused, "sampler", lambda: fused._sample)
    eager = model.predict(*args, generator=torch.Generator().manual_seed(9), guidance=w)
    assert torch.allclose(scripted.commands, eager.commands, atol=1e-5)
    assert torch.equal(scripted.mode_logits.argmax(-1), eager.mode_logits.argmax(-1))


@pytest.mark.parametrize("fused", [True, False])
@pytest.mark.parametrize("w", [1.0, 1.5])
def test_a_batch_with_one_generator_per_sample_equals_the_samples_one_by_one(fused, w):
    """What batching model calls across episodes relies on: sample i of the batch is what a batch of one
    gives with generator i (to float rounding of the larger GEMMs)."""
    model = make_model("ours").eval()
    model.fused_inference = fused
    batch = make_batch(6, 4)
    args = (batch["human"], batch["past"], batch["mood"])
    together = model.predict(*args, generator=[torch.Generator().manual_seed(s) for s in range(4)], guidance=w)
    for i in range(4):
        alone = model.predict(*(a[i:i + 1] for a in args), generator=torch.Generator().manual_seed(i), guidance=w)
        assert torch.allclose(together.commands[i:i + 1], alone.commands, atol=1e-5)
        assert torch.allclose(together.mode_logits[i:i + 1], alone.mode_logits, atol=1e-5)
    with pytest.raises(ValueError, match=r"one torch.Generator per sample"):
        model.predict(*args, generator=[torch.Generator()] * 3)


def test_step_emphasis_draws_the_noisy_steps_more_and_zero_keeps_the_uniform_draw():
    from autoop.model.config import ModelConfig

    uniform, emph = Diffusion(8), Diffusion(8, 1.0)
    g = lambda: torch.Generator().manual_seed(3)  # noqa: E731
    # 0: the very draw of every checkpoint before the setting
    assert torch.equal(uniform.sample_t(64, g(), torch.device("cpu")), torch.randint(0, 8, (64,), generator=g()))
    p = emph.step_probs
    assert float(p.sum()) == pytest.approx(1.0) and bool((p[1:] > p[:-1]).all())  # noisier: likelier
    abar = emph.alphas_cumprod.double()
    assert torch.allclose(p.double(), (1 - abar) / (1 - abar).sum(), atol=1e-6)
    t = emph.sample_t(40000, g(), torch.device("cpu"))
    freq = torch.bincount(t, minlength=8).double() / len(t)
    assert torch.allclose(freq, p.double(), atol=0.01)
    # stored with the model config; a checkpoint without it trains as before; bad values are refused
    doc = ModelConfig().to_dict()
    del doc["step_emphasis"]
    assert ModelConfig.from_dict(doc).step_emphasis == 0.0
    assert make_model("ours").diffusion.step_emphasis == 0.0
    for bad in (-1.0, 9.0, float("nan"), True, "1"):
        with pytest.raises(ValueError, match="step_emphasis"):
            ModelConfig(step_emphasis=bad)


def test_a_uniform_share_mixes_the_emphasis_with_the_uniform_draw():
    from autoop.model.config import ModelConfig

    pure, mixed, all_uniform = Diffusion(8, 3.0), Diffusion(8, 3.0, 0.5), Diffusion(8, 3.0, 1.0)
    g = lambda: torch.Generator().manual_seed(5)  # noqa: E731
    assert torch.allclose(mixed.step_probs, 0.5 / 8 + 0.5 * pure.step_probs, atol=1e-7)
    assert float(mixed.step_probs.sum()) == pytest.approx(1.0)
    # the low-noise steps keep at least the uniform share's draws; the noisiest stays the likeliest
    assert bool((mixed.step_probs >= 0.5 / 8 - 1e-7).all()) and int(mixed.step_probs.argmax()) == 7
    assert float(pure.step_probs[:4].sum()) < 0.06 and float(mixed.step_probs[:4].sum()) > 0.25
    t = mixed.sample_t(40000, g(), torch.device("cpu"))
    assert torch.allclose(torch.bincount(t, minlength=8).double() / len(t), mixed.step_probs.double(), atol=0.01)
    # a share of 1 is the uniform draw itself, and 0 the emphasis alone (the checkpoints before the setting)
    assert torch.equal(all_uniform.sample_t(64, g(), torch.device("cpu")), torch.randint(0, 8, (64,), generator=g()))
    assert torch.equal(Diffusion(8, 3.0, 0.0).sample_t(64, g(), torch.device("cpu")),
                       pure.sample_t(64, g(), torch.device("cpu")))
    doc = ModelConfig(step_emphasis=3.0, step_uniform=0.5).to_dict()
    assert ModelConfig.from_dict(doc).step_uniform == 0.5
    assert make_model("ours", step_emphasis=3.0, step_uniform=0.5).diffusion.step_uniform == 0.5
    del doc["step_uniform"]
    assert ModelConfig.from_dict(doc).step_uniform == 0.0
    for bad in (-0.1, 1.5, float("nan"), True, "0.5"):
        with pytest.raises(ValueError, match="step_uniform"):
            ModelConfig(step_uniform=bad)


def _prior_reference(model, prior, batch, seed, k):
    """The prior start written out with the training forward pass: the prior's raw x0, normalized by the
    diffusion model, noised to step k with the first draw, then denoised k .. 0 with the next draws."""
    net, diff, nz = model.network, model.diffusion, model.normalizer
    h, p, mood = nz.normalize_human(batch["human"]), nz.normalize_past(batch["past"]), batch["mood"]
    b = h.shape[0]
    g = torch.Generator().manual_seed(seed)
    draws = [torch.randn((b, N, 10), generator=g) for _ in range(diff.steps)]
    with torch.no_grad():
        x0_prior = nz.normalize_future(prior.predict(batch["human"], batch["past"], mood).commands)
        x = float(diff.sqrt_abar[k]) * x0_prior + float(diff.sqrt_one_minus_abar[k]) * draws[0]
        for j, t in enumerate(range(k, -1, -1)):
            x0 = net(x, torch.full((b,), t), h, p, mood).x0
            x = diff.posterior_step(x0, x, t, noise=draws[j + 1] if t else None)
    return nz.denormalize_future(x)


@pytest.mark.parametrize("fused", [True, False])
def test_the_prior_start_noises_the_priors_x0_to_its_step_and_denoises_from_there(fused):
    model, batch, args = _sampling_case(fused, 2, 3)
    prior = make_model("transformer", seed=5).eval()
    with torch.no_grad():  # a prior far from the diffusion model's own samples, so that its pull shows
        prior.network.command_head.bias.add_(3.0)
    model.config = model.network.config = replace(model.config, prior_step=3)
    with pytest.raises(ValueError, match="starts from a prior at step 3, but none is loaded"):
        model.predict(*args, torch.Generator().manual_seed(4))
    model.prior = prior
    for k in (0, 3, 7):
        model.config = model.network.config = replace(model.config, prior_step=k)
        got = model.predict(*args, torch.Generator().manual_seed(4)).commands
        assert torch.allclose(got, _prior_reference(model, prior, batch, 4, k), atol=1e-4), k
        # one by one with a generator each: the same windows as the batch
        one = model.predict(*(x[1:2] for x in args), [torch.Generator().manual_seed(4)]).commands
        each = model.predict(*args, [torch.Generator().manual_seed(s) for s in (9, 4, 7)]).commands
        assert torch.allclose(one[0], each[1], atol=1e-5)
    # the window depends on the prior's x0 at a start (even at T-1: sqrt(abar) is small, not 0), never without
    at3 = model.predict(*args, torch.Generator().manual_seed(4)).commands
    model.config = model.network.config = replace(model.config, prior_step=None)
    free = model.predict(*args, torch.Generator().manual_seed(4)).commands
    with torch.no_grad():
        prior.network.command_head.bias.add_(1.0)
    assert torch.equal(model.predict(*args, torch.Generator().manual_seed(4)).commands, free)
    model.config = model.network.config = replace(model.config, prior_step=3)
    own = model.predict(*args, torch.Generator().manual_seed(4))
    assert not torch.allclose(own.commands, at3, atol=1e-3)
    # prior_heads: the same continuous sample, the prior's behavior and mode logits
    model.config = model.network.config = replace(model.config, prior_heads=True)
    both, theirs = model.predict(*args, torch.Generator().manual_seed(4)), prior.predict(*args)
    assert torch.equal(both.commands, own.commands)
    assert torch.equal(both.behavior_logits, theirs.behavior_logits) and torch.equal(both.mode_logits, theirs.mode_logits)
    assert not torch.allclose(own.mode_logits, theirs.mode_logits, atol=1e-3)
    with pytest.raises(ValueError, match="prior_heads: needs a prior"):
        replace(model.config, prior_step=None)
    # prior_channels: those channels as the prior sends them, the others the same refined sample
    model.config = model.network.config = replace(model.config, prior_channels=("walk.yaw_rate", "head.roll"))
    mixed = model.predict(*args, torch.Generator().manual_seed(4)).commands
    assert torch.equal(mixed[..., [2, 5]], theirs.commands[..., [2, 5]])
    rest = [i for i in range(10) if i not in (2, 5)]
    assert torch.equal(mixed[..., rest], own.commands[..., rest])
    for bad in (("walk.yaw",), ("head.roll", "head.roll"), "head.roll"):
        with pytest.raises(ValueError, match="prior_channels: expected distinct channel names"):
            replace(model.config, prior_channels=bad)
    with pytest.raises(ValueError, match="prior_channels: needs a prior"):
        replace(model.config, prior_step=None, prior_heads=False)


def test_a_sampler_start_takes_its_noise_and_refuses_other_counts():
    diff = Diffusion(8)
    like = torch.zeros(2, 3)
    draws = diff.draw_noise((2, 3), like, torch.Generator().manual_seed(0))
    steps = []
    full = diff.sample(lambda x, t: steps.append(t) or x * 0.5, (2, 3), like, noise=draws)
    assert steps == list(range(7, -1, -1))
    assert torch.equal(diff.sample(lambda x, t: x * 0.5, (2, 3), like, noise=draws, start=7), full)
    steps.clear()
    diff.sample(lambda x, t: steps.append(t) or x * 0.5, (2, 3), like, noise=draws[:3], start=2)
    assert steps == [2, 1, 0]
    with pytest.raises(ValueError, match="expected 3 tensors"):
        diff.sample(lambda x, t: x, (2, 3), like, noise=draws, start=2)
    with pytest.raises(ValueError, match=r"start: expected a step in 0\.\.7"):
        diff.sample(lambda x, t: x, (2, 3), like, noise=draws, start=8)
    with pytest.raises(ValueError, match="give the noise too"):
        diff.sample(lambda x, t: x, (2, 3), like, start=2)


@pytest.mark.parametrize("variant", ["ours", "transformer"])
def test_channel_weights_weigh_each_channel_of_the_continuous_loss(variant):
    from autoop.model.config import ModelConfig
    from interface.channels import CHANNEL_NAMES

    batch = make_batch(3, 6)

    def loss(**w):
        model = make_model(variant, channel_weights=w).eval()  # the same initial weights for every call
        return float(model.loss(batch, torch.Generator().manual_seed(1))["continuous"].detach())

    plain = loss()
    # every channel weighed alike is the plain MSE (the weights are divided by their mean)
    assert loss(**dict.fromkeys(CHANNEL_NAMES, 2.5)) == pytest.approx(plain, rel=1e-5)
    # one channel at a: (a e + S - e) / (a + 9) with S = 10 x plain; two weights give e, a third must agree
    yaw = "walk.yaw_rate"
    l2, l5, l9 = loss(**{yaw: 2.0}), loss(**{yaw: 5.0}), loss(**{yaw: 9.0})
    s = 10 * plain
    e = (l5 * 14 - s) / 4
    assert (l2 * 11 - s) / 1 == pytest.approx(e, rel=1e-4, abs=1e-6)
    assert l9 == pytest.approx((9 * e + s - e) / 18, rel=1e-4)
    assert (l5 > plain) == (e > plain)  # the yaw channel's own error weighs more
    # stored with the model config in channel order; an old config has none; bad names and values are refused
    cfg = ModelConfig(channel_weights={"walk.yaw_rate": 3, "walk.vx": 2.0})
    assert list(cfg.channel_weights) == ["walk.vx", "walk.yaw_rate"]
    assert ModelConfig.from_dict(cfg.to_dict()) == cfg
    w = cfg.loss_channel_weights()
    assert len(w) == 10 and sum(w) == pytest.approx(10.0) and w[CHANNEL_NAMES.index(yaw)] == pytest.approx(3 / 1.3)
    doc = ModelConfig().to_dict()
    del doc["channel_weights"]
    assert ModelConfig.from_dict(doc).channel_weights == {}
    with pytest.raises(ValueError, match=r"channel_weights.*walk\.yaw"):
        ModelConfig(channel_weights={"walk.yaw": 2.0})
    for bad in (0.0, -1.0, float("nan"), True, "2"):
        with pytest.raises(ValueError, match=r"channel_weights\['walk.vx'\]"):
            ModelConfig(channel_weights={"walk.vx": bad})
    with pytest.raises(ValueError, match="channel_weights"):
        ModelConfig(channel_weights=[("walk.vx", 2.0)])
