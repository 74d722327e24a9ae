"""heads_context = "condition": the behavior and mode heads read the history alone (docs/model.md)."""

from __future__ import annotations

import pytest
import torch

from autoop.model import ModelConfig
from autoop.model.network import heads_context_mask
from model_factories import HISTORY_TOKENS, N, make_batch, make_model, one_thread  # noqa: F401


def _heads(model, x_t, t, batch):
    nz, net = model.normalizer, model.network
    h, p = nz.normalize_human(batch["human"]), nz.normalize_past(batch["past"])
    with torch.no_grad():
        out = net(x_t, t, h, p, batch["mood"])
    return out.x0, out.behavior_logits, out.mode_logits


@pytest.mark.parametrize("history", HISTORY_TOKENS)
@pytest.mark.parametrize("context,heads_move", [("condition", False), ("all", True)])
def test_condition_heads_do_not_read_the_noisy_future_or_the_step(context, heads_move, history):
    model = make_model("ours", history=history, heads_context=context).eval()
    batch = make_batch(0, 3)
    g = torch.Generator().manual_seed(0)
    a = _heads(model, torch.randn(3, N, 10, generator=g), torch.full((3,), 1), batch)
    b = _heads(model, 3.0 * torch.randn(3, N, 10, generator=g), torch.full((3,), 6), batch)
    # the commands always depend on x_t and t; the heads only where they may attend to them
    assert (a[0] - b[0]).abs().max() > 1e-3
    for one, two in ((a[1], b[1]), (a[2], b[2])):
        finite = torch.isfinite(one)
        assert ((one[finite] - two[finite]).abs().max() > 1e-4) == heads_move


@pytest.mark.parametrize("history", HISTORY_TOKENS)
def test_condition_heads_still_read_the_history_and_the_outputs_still_read_the_heads_context(history):
    model = make_model("ours", history=history, heads_context="condition").eval()
    batch = make_batch(0, 3)
    other = dict(batch, human=torch.randn_like(batch["human"]))
    x_t, t = torch.randn(3, N, 10, generator=torch.Generator().manual_seed(1)), torch.full((3,), 3)
    a, b = _heads(model, x_t, t, batch), _heads(model, x_t, t, other)
    assert (a[2] - b[2]).abs().max() > 1e-4 and (a[0] - b[0]).abs().max() > 1e-4


@pytest.mark.parametrize("layers", [1, 2])
def test_the_mask_changes_the_heads_and_from_two_layers_on_the_commands(layers):
    """(The fused path equals the plain encoder with the mask too: tests/test_model_network.py.)"""
    batch = make_batch(1, 3)
    args = (batch["human"], batch["past"], batch["mood"])
    a, c = (make_model("ours", num_layers=layers, heads_context=ctx).eval().predict(
        *args, generator=torch.Generator().manual_seed(4), guidance=1.7) for ctx in ("condition", "all"))
    assert not torch.allclose(a.mode_logits, c.mode_logits, atol=1e-3)
    # one layer: the output rows read the first layer's inputs, which the mask does not change
    assert torch.allclose(a.commands, c.commands, atol=1e-5) == (layers == 1)


def test_mask_layout_blocks_only_the_condition_rows():
    cfg = ModelConfig(heads_context="condition")  # step, mood, human, past, 2 queries, 25 outputs
    mask = heads_context_mask(cfg)
    assert mask.shape == (cfg.sequence_length, cfg.sequence_length) == (31, 31)
    assert not mask[0].any() and not mask[6:].any()  # the step and output rows attend to everything
    assert mask[1:6, 0].all() and mask[1:6, 6:].all() and not mask[1:6, 1:6].any()
    assert heads_context_mask(ModelConfig()).numel() == 0


def test_unknown_heads_context_and_old_configs():
    with pytest.raises(ValueError, match="heads_context: expected one of all, condition"):
        ModelConfig(heads_context="outputs")
    d = ModelConfig(heads_context="condition").to_dict()
    assert ModelConfig.from_dict(d).heads_context == "condition"
    del d["heads_context"]  # a checkpoint from before the option reads as the shipped behavior
    assert ModelConfig.from_dict(d).heads_context == "all"


def test_condition_heads_train_and_round_trip_a_checkpoint(tmp_path):
    from autoop.model import load_checkpoint, save_checkpoint

    model = make_model("ours", heads_context="condition")
    batch = make_batch(2, 4)
    loss = model.loss(batch, torch.Generator().manual_seed(0))["total"]
    loss.backward()
    assert torch.isfinite(loss)
    assert model.network.mode_query.grad is not None and model.network.mode_query.grad.abs().sum() > 0
    model.eval()
    save_checkpoint(tmp_path / "run", model, extra={"data_fingerprint": "x", "seed": 0, "steps": 1})
    loaded, _ = load_checkpoint(tmp_path / "run")
    assert loaded.config.heads_context == "condition"
    args = (batch["human"], batch["past"], batch["mood"])
    a = model.predict(*args, generator=torch.Generator().manual_seed(2))
    b = loaded.eval().predict(*args, generator=torch.Generator().manual_seed(2))
    assert torch.allclose(a.commands, b.commands, atol=1e-5) and torch.allclose(a.mode_logits, b.mode_logits)
