"""Training-time augmentations (autoop.train.augment)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from autoop.train.augment import augment_batch
from autoop.train.config import ConfigError, TrainConfig


def _batch(b: int = 400, m: int = 15, n: int = 25) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(1)
    past = torch.rand(b, m, 11, generator=g) * 0.4 - 0.2  # well inside [-1, 1]: no clipping
    past[..., 9] = 0.5  # gait.energy lives in [0, 1]
    past[..., 10] = (torch.rand(b, 1, generator=g) < 0.5).float()
    return {"human": torch.rand(b, m, 8, generator=g), "past": past, "future": torch.rand(b, n, 10, generator=g),
            "behavior": torch.zeros(b, dtype=torch.int64)}


def _aug(batch, seed=0, **kw):
    args = {"height_aug": 0.0, "command_aug": 0.5, "command_aug_prob": 0.5, "past_std": np.full(10, 0.2)}
    args.update(kw)
    return augment_batch(batch, generator=torch.Generator().manual_seed(seed), **args)


def test_command_shift_is_one_constant_offset_per_window_and_channel_and_leaves_the_target():
    batch = _batch()
    before = {k: v.clone() for k, v in batch.items()}
    out = _aug(batch)
    for k in batch:  # inputs untouched
        assert torch.equal(batch[k], before[k])
    assert torch.equal(out["future"], batch["future"]) and torch.equal(out["human"], batch["human"])
    assert torch.equal(out["past"][..., 10], batch["past"][..., 10])  # the mode flag is not shifted
    shift = out["past"][..., :10] - batch["past"][..., :10]
    unclipped = (out["past"][..., :9].abs() < 1.0).all(dim=(1, 2))
    # constant over the M frames of a window (where nothing was clipped)
    spread = (shift.max(dim=1).values - shift.min(dim=1).values)[unclipped, :9]
    assert float(spread.max()) < 1e-6
    shifted = shift.abs().amax(dim=(1, 2)) > 0
    assert 0.4 < float(shifted.float().mean()) < 0.6  # command_aug_prob = 0.5
    per_channel_std = shift[shifted][:, 0, :9].std(dim=0)
    assert torch.allclose(per_channel_std, torch.full((9,), 0.5 * 0.2), rtol=0.25)  # command_aug * past_std


def test_command_shift_stays_in_the_channel_ranges_and_is_reproducible():
    batch = _batch()
    out = _aug(batch, command_aug=20.0, command_aug_prob=1.0)
    past = out["past"]
    assert float(past[..., :9].min()) >= -1.0 and float(past[..., :9].max()) <= 1.0
    assert float(past[..., 9].min()) >= 0.0 and float(past[..., 9].max()) <= 1.0
    assert torch.equal(_aug(batch, seed=3)["past"], _aug(batch, seed=3)["past"])
    assert not torch.equal(_aug(batch, seed=3)["past"], _aug(batch, seed=4)["past"])


def test_disabled_augmentations_return_the_batch_unchanged_and_height_moves_only_z():
    batch = _batch()
    out = _aug(batch, command_aug=0.0)
    assert all(torch.equal(out[k], batch[k]) for k in batch)
    out = _aug(batch, command_aug=0.0, height_aug=0.3)
    dz = out["human"] - batch["human"]
    assert float(dz[..., [0, 1, 3, 4, 5, 6, 7]].abs().max()) == 0.0
    assert 0.0 < float(dz[..., 2].abs().max()) <= 0.3


@pytest.mark.parametrize("field,value", [("command_aug", -0.1), ("command_aug_prob", 1.5), ("command_aug_prob", True)])
def test_bad_augmentation_settings_are_refused(field, value):
    with pytest.raises(ConfigError, match=field):
        TrainConfig(**{field: value})


def test_mode_flip_flips_the_whole_past_mode_flag_of_a_fraction_of_the_windows():
    batch = _batch()
    out = _aug(batch, command_aug=0.0, mode_aug_prob=0.3)
    flag, before = out["past"][..., 10], batch["past"][..., 10]
    flipped = (flag != before).any(dim=1)
    assert torch.equal(flag[flipped], 1.0 - before[flipped]) and torch.equal(flag[~flipped], before[~flipped])
    assert 0.2 < float(flipped.float().mean()) < 0.4
    assert torch.equal(out["past"][..., :10], batch["past"][..., :10]) and torch.equal(batch["past"][..., 10], before)
