"""The mode head's switch weight (ModelConfig.mode_switch_weight): the loss, old checkpoints, the read-out."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from autoop.model import ModelConfig, load_checkpoint
from autoop.model.checkpoint import default_checkpoint
from autoop.runtime.predictor import _probabilities, mode_read_weights
from model_factories import make_batch, make_model, one_thread  # noqa: F401


def _batch(switching: list[bool]) -> dict[str, torch.Tensor]:
    """Windows labelled walk (mode 0) whose last past frame is stand where ``switching``, walk elsewhere."""
    batch = make_batch(3, len(switching))
    batch["past"][:, -1, 10] = torch.tensor([0.0 if s else 1.0 for s in switching])
    batch["mode"][:] = 0
    batch["mode"][1] = 1  # one stand label: a switch exactly where its past frame is walk
    return batch


def test_switch_weight_reweights_the_windows_that_switch():
    # the deterministic baseline: its mode logits do not depend on diffusion noise, so sub-batches compare
    plain, weighted = (make_model("transformer", seed=1, mode_switch_weight=s).eval() for s in (1.0, 4.0))
    switching = [True, False, True, False, False, False]
    batch = _batch(switching)
    past_walk = batch["past"][:, -1, 10] > 0.5
    switch = (batch["mode"] == 0) != past_walk  # mode 0 is walk
    assert switch.tolist() == [True, True, True, False, False, False]
    wc = plain.mode_weights[batch["mode"]]
    with torch.no_grad():
        logits = plain.network(None, None, plain.normalizer.normalize_human(batch["human"]),
                               plain.normalizer.normalize_past(batch["past"]), batch["mood"], None).mode_logits
        ce = torch.nn.functional.cross_entropy(logits, batch["mode"], reduction="none")
        w = wc * torch.where(switch, 4.0, 1.0)
        expected = float((w * ce).sum() / w.sum())
        assert float(weighted.loss(batch)["mode"]) == pytest.approx(expected, rel=1e-5)
        assert float(plain.loss(batch)["mode"]) == pytest.approx(float((wc * ce).sum() / wc.sum()), rel=1e-5)
        # where no window switches (or every one does) the weight cancels out
        for same in ([0, 1, 2], [3, 4, 5]):
            sub = {k: v[same] for k, v in batch.items()}
            assert float(weighted.loss(sub)["mode"]) == pytest.approx(float(plain.loss(sub)["mode"]), rel=1e-6)


def test_older_checkpoints_load_with_switch_weight_one_and_bad_weights_are_refused():
    doc = ModelConfig().to_dict()
    del doc["mode_switch_weight"]
    assert ModelConfig.from_dict(doc).mode_switch_weight == 1.0
    model = load_checkpoint(default_checkpoint())[0]
    assert model.config.mode_switch_weight >= 1.0
    for bad in (0.0, -1.0, float("nan"), True, "5"):
        with pytest.raises(ValueError, match="mode_switch_weight"):
            ModelConfig(mode_switch_weight=bad)
    with pytest.raises(ValueError, match="unknown key"):
        ModelConfig.from_dict({**doc, "mode_switch_wieght": 2.0})


def test_the_sampled_read_out_divides_the_switch_weight_out():
    class_w = np.array([1.2, 1.0])  # walk, stand
    assert mode_read_weights(class_w, "stand", 5.0).tolist() == pytest.approx([6.0, 1.0])
    assert mode_read_weights(class_w, "walk", 5.0).tolist() == pytest.approx([1.2, 5.0])
    # a head trained with weights w answers q_c ~ p_c w_c: dividing them out recovers p
    p = np.array([0.1, 0.9])
    w = mode_read_weights(class_w, "stand", 5.0)
    q = p * w / (p * w).sum()
    assert _probabilities(np.log(q), w) == pytest.approx(p)


def test_a_checkpoint_declares_its_read_out_and_the_runtime_may_override_it():
    from autoop.runtime import RuntimeConfig, StreamingPredictor

    sampled = make_model("ours", discrete="sample").eval()
    assert StreamingPredictor(sampled, "default", RuntimeConfig()).discrete == "sample"
    assert StreamingPredictor(sampled, "default", RuntimeConfig(discrete="argmax")).discrete == "argmax"
    assert StreamingPredictor(make_model("ours").eval(), "default", RuntimeConfig()).discrete == "argmax"
    doc = ModelConfig().to_dict()
    del doc["discrete"]
    assert ModelConfig.from_dict(doc).discrete == "argmax"  # checkpoints from before the field
    with pytest.raises(ValueError, match="discrete"):
        ModelConfig(discrete="threshold")
