"""Training-time augmentations of a batch of windows (docs/training.md, "Augmentations").

* **Height** (the paper's): a uniform per-window offset in ``[-height_aug, +height_aug]`` metres added to the
  human head's z (robot-heading frame, z up), for people of other heights.
* **Past-command perturbation** (ours, against the copycat problem): with probability ``command_aug_prob``
  a window's past commands are shifted by one constant offset per channel, drawn from
  ``N(0, (command_aug * std_c)^2)`` with ``std_c`` the channel's standard deviation in the training windows
  (the normalizer's ``past_std``), and clipped to the channel range. The future (the target) is left as the
  operator sent it. In the recordings the last sent command already predicts the next half second almost
  perfectly (the operator's sticks lag their targets by ~0.2 s), so a model trained on clean windows
  learns "keep doing what you did" and ignores the person: in closed loop it starts from a neutral stand
  and stays there. Shifted windows show it states the operator never left and how the operator's commands
  relate to the person from there (DART-style noise injection, applied to recorded windows).
* **Past-mode flip** (ours, the same problem for the mode head): with probability ``mode_aug_prob`` a
  window's past mode flag (all M frames) is replaced by the other mode, the target mode left as recorded.
  Trained on clean windows the mode head copies the flag (validation cross-entropy 0.06) and in closed loop
  stays in stand with the person 2.8 m away, where the operator walks toward them.

All randomness comes from the generator given, so a training step is reproducible.
"""

from __future__ import annotations

import numpy as np
import torch

from interface import HIGH, LOW, NUM_CHANNELS

_LOW, _HIGH = torch.from_numpy(np.asarray(LOW, np.float32)), torch.from_numpy(np.asarray(HIGH, np.float32))


def augment_batch(batch: dict[str, torch.Tensor], *, height_aug: float, command_aug: float,
                  command_aug_prob: float, past_std: np.ndarray, generator: torch.Generator,
                  mode_aug_prob: float = 0.0) -> dict[str, torch.Tensor]:
    """A copy of ``batch`` with the augmentations applied (the input tensors are not modified).

    Args:
        batch: ``human (B, M, 8)``, ``past (B, M, 11)`` raw units, and the other keys (passed through).
        height_aug: half-width (m) of the height offset; 0 disables.
        command_aug: offset standard deviation in units of each channel's ``past_std``; 0 disables.
        command_aug_prob: fraction of windows whose past commands are shifted.
        past_std: ``(10,)`` per-channel standard deviation of the past commands (raw channel units).
        generator: source of the random draws.
        mode_aug_prob: fraction of the windows whose past mode flag is flipped.
    """
    out = dict(batch)
    b = batch["human"].shape[0]
    if height_aug > 0:
        dz = (torch.rand(b, 1, generator=generator) * 2.0 - 1.0) * height_aug
        human = batch["human"].clone()
        human[..., 2] += dz
        out["human"] = human
    shift_commands = command_aug > 0 and command_aug_prob > 0
    if shift_commands or mode_aug_prob > 0:
        past = batch["past"].clone()
        if shift_commands:
            std = torch.tensor(np.asarray(past_std, dtype=np.float32))
            shift = torch.randn(b, 1, NUM_CHANNELS, generator=generator) * (command_aug * std)
            shift = shift * (torch.rand(b, 1, 1, generator=generator) < command_aug_prob)
            past[..., :NUM_CHANNELS] = (past[..., :NUM_CHANNELS] + shift).clamp(_LOW, _HIGH)
        if mode_aug_prob > 0:
            flip = torch.rand(b, 1, generator=generator) < mode_aug_prob
            past[..., NUM_CHANNELS] = torch.where(flip, 1.0 - past[..., NUM_CHANNELS], past[..., NUM_CHANNELS])
        out["past"] = past
    return out
