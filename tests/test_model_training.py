"""The tiny model learns: the continuous loss collapses on a small set, the heads learn a planted pattern."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from interface.behaviors import behavior
from interface.moods import mood_index
from model_factories import HISTORY_TOKENS, make_batch, make_model, one_thread  # noqa: F401


def _eval_loss(model, batch, key="continuous"):
    g = torch.Generator().manual_seed(123)
    model.eval()
    with torch.no_grad():
        value = float(np.mean([float(model.loss(batch, g)[key]) for _ in range(8)]))
    model.train()
    return value


def _train(model, batch, steps, lr=3e-3, seed=0):
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    g = torch.Generator().manual_seed(seed)
    model.train()
    for _ in range(steps):
        losses = model.loss(batch, g)
        opt.zero_grad()
        losses["total"].backward()
        opt.step()
    return losses


def _smooth_targets(batch):
    """Future commands that are a smooth function of the last human pose (learnable, not noise)."""
    t = torch.linspace(0, 1, batch["future"].shape[1])[None, :, None]
    last = batch["human"][:, -1:, :]
    batch["future"] = torch.sin(3 * t * last[..., :1] + last[..., 1:2]).expand(-1, -1, 10) + batch["future"][:, :1]
    return batch


@pytest.mark.parametrize("history", HISTORY_TOKENS)
@pytest.mark.parametrize("variant,steps", [("ours", 300), ("transformer", 150)])
def test_tiny_model_overfits_a_small_set(variant, steps, history):
    model = make_model(variant, history=history)
    batch = _smooth_targets(make_batch(0, 16))
    before = _eval_loss(model, batch)
    losses = _train(model, batch, steps)
    after = _eval_loss(model, batch)
    assert set(losses) == {"total", "continuous", "behavior", "mode"}
    assert before / after > 10, (before, after)


@pytest.mark.parametrize("history", HISTORY_TOKENS)
def test_heads_learn_a_planted_discrete_pattern(history):
    """Behavior nod iff the human stands to the robot's left (y > 0); stand mode iff the human is ahead.

    96 training windows: the single history token's MLP sees all 15 frames' noise channels at once and
    needs more samples than the per-frame encoder to generalize (measured at 48 windows: 0.83-0.94
    behavior accuracy for ``single`` over three seeds, 1.0 for ``frame``; at 96: 0.97-1.0).
    """
    model = make_model("ours", history=history)
    nod = behavior("nod").id  # used by the default mood

    def planted(seed, n):
        batch = make_batch(seed, n, mood=mood_index("default"))
        g = torch.Generator().manual_seed(seed)
        side = torch.randint(0, 2, (n,), generator=g) * 2 - 1
        ahead = torch.randint(0, 2, (n,), generator=g) * 2 - 1
        batch["human"][..., 1] = side[:, None] * (0.5 + torch.rand(n, 1, generator=g))
        batch["human"][..., 0] = ahead[:, None] * (0.5 + torch.rand(n, 1, generator=g))
        batch["behavior"] = torch.where(side > 0, nod, 0)
        batch["mode"] = (ahead > 0).long()
        return batch

    train, test = planted(0, 96), planted(1, 64)
    _train(model, train, 120, lr=3e-3)
    model.eval()
    pred = model.predict(test["human"], test["past"], test["mood"], torch.Generator().manual_seed(0))
    behavior_acc = (pred.behavior_logits.argmax(-1) == test["behavior"]).float().mean()
    mode_acc = (pred.mode_logits.argmax(-1) == test["mode"]).float().mean()
    assert behavior_acc > 0.85 and mode_acc > 0.85, (float(behavior_acc), float(mode_acc))


def test_loss_is_seeded_and_masking_happens_only_in_training_mode():
    model = make_model("ours", seed=1)
    # residual off: with it the target itself (future minus the last past command) depends on the past
    model = type(model)(replace(model.config, cond_mask_prob=1.0, residual=False), model.normalizer,
                        model.behavior_weights, model.mode_weights)
    batch = make_batch(0, 8)
    other = dict(batch, past=torch.rand_like(batch["past"]))
    a = model.loss(batch, torch.Generator().manual_seed(1))["total"]
    b = model.loss(batch, torch.Generator().manual_seed(1))["total"]
    assert torch.equal(a, b)  # tiny preset has no dropout: the generator is the only randomness
    # every sample's past commands masked in training: the loss does not see them
    assert torch.equal(a, model.loss(other, torch.Generator().manual_seed(1))["total"])
    model.eval()
    assert not torch.equal(model.loss(batch, torch.Generator().manual_seed(1))["total"],
                           model.loss(other, torch.Generator().manual_seed(1))["total"])
