"""Model configs: presets, variants, JSON round trip and refusals."""

from __future__ import annotations

from dataclasses import replace

import pytest

from autoop.model import VARIANTS, ModelConfig, model_config
from interface.errors import UnknownNameError


def test_default_preset_has_the_paper_sizes():
    cfg = model_config("default", "ours")
    assert (cfg.latent_dim, cfg.ff_dim, cfg.num_heads, cfg.num_layers) == (128, 256, 2, 2)
    assert (cfg.past_frames, cfg.future_frames, cfg.diffusion_steps) == (15, 25, 8)
    assert cfg.pe_dropout == 0.0 and cfg.cond_mask_prob == 0.5 and cfg.diffusion and not cfg.residual
    assert 1.0 <= cfg.guidance <= 2.0
    assert cfg.history_tokens == "single" and cfg.sequence_length == 31


def test_variants_change_what_docs_say():
    c = {v: model_config("default", v) for v in VARIANTS}
    assert not c["transformer"].diffusion and not c["transformer"].guided
    assert c["w_dropout"].pe_dropout == 0.1
    assert not c["wo_human"].use_human and c["wo_human"].use_commands
    assert not c["wo_commands"].use_commands and not c["wo_commands"].guided
    assert (c["ours50"].future_frames, c["ours75"].future_frames) == (50, 75)
    assert all(cfg.variant == v for v, cfg in c.items())
    tiny = model_config("tiny", "ours")
    assert (tiny.latent_dim, tiny.ff_dim, tiny.num_layers) == (32, 64, 1)


@pytest.mark.parametrize("history", ["single", "frame"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_dict_round_trip(variant, history):
    cfg = replace(model_config("tiny", variant), history_tokens=history)
    d = cfg.to_dict()
    assert d["history_tokens"] == history and ModelConfig.from_dict(d) == cfg


def test_history_tokens_is_required_in_a_dict():
    d = model_config().to_dict()
    del d["history_tokens"]
    with pytest.raises(ValueError, match=r"missing key.*history_tokens"):
        ModelConfig.from_dict(d)


def test_from_dict_names_missing_and_unknown_keys():
    d = model_config().to_dict()
    del d["latent_dim"]
    d["latent"] = 3
    with pytest.raises(ValueError, match=r"missing key.*latent_dim.*unknown key.*latent"):
        ModelConfig.from_dict(d)


def test_unknown_names_list_the_valid_ones():
    with pytest.raises(UnknownNameError, match="ours, transformer, w_dropout"):
        model_config("default", "ourz")
    with pytest.raises(UnknownNameError, match="default, tiny"):
        model_config("huge", "ours")


def test_bad_values_are_refused():
    with pytest.raises(ValueError, match="divisible"):
        ModelConfig(latent_dim=30, num_heads=4)
    with pytest.raises(ValueError, match="cond_mask_prob"):
        ModelConfig(cond_mask_prob=1.5)
    with pytest.raises(ValueError, match="history_tokens: expected one of single, frame, got 'frames'"):
        ModelConfig(history_tokens="frames")
