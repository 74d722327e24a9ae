"""Seeded builders shared by the model tests: a small Normalizer, synthetic batches, a tiny model."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
import torch

from autoop.model import CommandModel, Normalizer, model_config

M, N = 15, 25


def make_arrays(seed: int, samples: int, n: int = N) -> dict[str, np.ndarray]:
    """Random raw-unit windows: human (S, M, 8) with tracked = 1, past (S, M, 11), future (S, n, 10)."""
    rng = np.random.default_rng(seed)
    human = rng.normal(size=(samples, M, 8)).astype(np.float32)
    human[..., 7] = 1.0
    past = rng.uniform(-1, 1, size=(samples, M, 11)).astype(np.float32)
    past[..., 10] = rng.integers(0, 2, size=(samples, 1))
    future = rng.uniform(-1, 1, size=(samples, n, 10)).astype(np.float32)
    return {"human": human, "past": past, "future": future}


def make_normalizer(seed: int = 0) -> Normalizer:
    a = make_arrays(seed, 32)
    return Normalizer.fit(a["human"], a["past"], a["future"])


def make_batch(seed: int, samples: int, n: int = N, mood: int = 0) -> dict[str, torch.Tensor]:
    """A batch in the layout of ``CommandModel.loss`` (behavior ``none``, walk mode, one mood)."""
    a = make_arrays(seed, samples, n)
    batch = {k: torch.from_numpy(v) for k, v in a.items()}
    batch["behavior"] = torch.zeros(samples, dtype=torch.int64)
    batch["mode"] = torch.zeros(samples, dtype=torch.int64)
    batch["mood"] = torch.full((samples,), mood, dtype=torch.int64)
    return batch


#: Both layouts of the history (ModelConfig.history_tokens), for tests parametrized over them.
HISTORY_TOKENS = ("single", "frame")


def make_model(variant: str = "ours", seed: int = 0, preset: str = "tiny", history: str | None = None,
               **changes) -> CommandModel:
    """A freshly initialized model (initialization seeded without touching torch's global generator).

    ``history`` sets ``history_tokens`` (None: the config's default); ``changes`` are other config fields.
    """
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        cfg = model_config(preset, variant)
        if history is not None:
            changes["history_tokens"] = history
        cfg = replace(cfg, **changes)
        return CommandModel(cfg, make_normalizer(), torch.linspace(0.5, 2.0, 16), torch.tensor([1.0, 2.0]))


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Small models run fastest on one thread (and two test processes would fight over 2 cores)."""
    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
