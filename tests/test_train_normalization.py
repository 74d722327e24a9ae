"""The Normalizer: fitted statistics, JSON round trip, refused dicts, torch helpers."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from autoop.model.normalization import STD_FLOOR, Normalizer


def _fitted(seed: int = 0) -> tuple[Normalizer, np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    human = rng.normal(2.0, 3.0, size=(40, 15, 8)).astype(np.float32)
    human[..., 7] = rng.random((40, 15)) > 0.3
    human[human[..., 7] == 0, :7] = 1000.0  # untracked frames must not count
    past = rng.normal(size=(40, 15, 11)).astype(np.float32)
    past[..., 3] = 0.25  # a constant channel: std floored
    future = rng.normal(-1.0, 0.5, size=(40, 25, 10)).astype(np.float32)
    return Normalizer.fit(human, past, future), human, past, future


def test_fit_uses_tracked_frames_and_floors_the_std():
    n, human, past, future = _fitted()
    tracked = human[human[..., 7] == 1, :7]
    np.testing.assert_allclose(n.human_mean, tracked.mean(axis=0), rtol=1e-5)
    np.testing.assert_allclose(n.human_std, tracked.std(axis=0), rtol=1e-5)
    assert n.past_std[3] == pytest.approx(STD_FLOOR) and n.past_mean[3] == pytest.approx(0.25)
    np.testing.assert_allclose(n.future_mean, future.reshape(-1, 10).mean(axis=0), rtol=1e-5, atol=1e-6)
    assert all(getattr(n, f).dtype == np.float32 for f in ("human_mean", "past_std", "future_std"))
    untracked = human.copy()
    untracked[..., 7] = 0  # nothing tracked: every frame counts
    np.testing.assert_allclose(Normalizer.fit(untracked, past, future).human_mean,
                               human[..., :7].reshape(-1, 7).mean(axis=0), rtol=1e-5)
    with pytest.raises(ValueError, match="human must have shape"):
        Normalizer.fit(human[..., :7], past, future)


def test_repeats_count_a_window_as_often_as_copies_of_it_would():
    _, human, past, future = _fitted(1)
    repeats = np.random.default_rng(2).integers(0, 4, size=40)
    repeats[0] = 1
    weighted = Normalizer.fit(human, past, future, repeats)
    copies = Normalizer.fit(*(np.repeat(a, repeats, axis=0) for a in (human, past, future)))
    for k, v in weighted.to_dict().items():
        np.testing.assert_allclose(v, copies.to_dict()[k], rtol=1e-5, atol=1e-7, err_msg=k)
    assert weighted.to_dict() != Normalizer.fit(human, past, future).to_dict()
    for bad in (np.ones(39, dtype=int), np.full(40, 0.5), -np.ones(40, dtype=int), np.zeros(40, dtype=int)):
        with pytest.raises(ValueError, match="repeats must be 40 non-negative integers"):
            Normalizer.fit(human, past, future, bad)


def test_json_round_trip_is_exact():
    n = _fitted()[0]
    back = Normalizer.from_dict(json.loads(json.dumps(n.to_dict())))
    assert back == n
    for f in ("human_mean", "human_std", "past_mean", "past_std", "future_mean", "future_std"):
        np.testing.assert_array_equal(getattr(back, f), getattr(n, f))


@pytest.mark.parametrize("change, message", [
    (lambda d: d.pop("past_std"), "missing key"),
    (lambda d: d.update(extra=[1.0]), "unknown key"),
    (lambda d: d.update(human_mean=[0.0] * 6), "human_mean: expected a list of 7"),
    (lambda d: d.update(future_mean="abc"), "future_mean: expected a list of 10"),
    (lambda d: d["past_mean"].__setitem__(0, float("nan")), "finite"),
    (lambda d: d["future_std"].__setitem__(2, 0.0), "positive"),
    (lambda d: d["human_std"].__setitem__(1, -1.0), "positive"),
    (lambda d: d["human_std"].__setitem__(1, "1"), "numbers"),
    (lambda d: d["human_std"].__setitem__(1, True), "numbers"),
])
def test_bad_dicts_are_refused(change, message):
    d = _fitted()[0].to_dict()
    change(d)
    with pytest.raises(ValueError, match=message):
        Normalizer.from_dict(d)


def test_not_a_dict_is_refused():
    with pytest.raises(ValueError, match="JSON object"):
        Normalizer.from_dict([1, 2, 3])


def test_torch_helpers_keep_flags_dtype_and_invert():
    n = _fitted()[0]
    human = torch.randn(4, 15, 8, dtype=torch.float64)
    human[..., 7] = 1.0
    out = n.normalize_human(human)
    assert out.dtype == torch.float64 and out.shape == human.shape
    assert torch.equal(out[..., 7], human[..., 7])
    mean = torch.tensor(n.human_mean, dtype=torch.float64)
    std = torch.tensor(n.human_std, dtype=torch.float64)
    torch.testing.assert_close(out[..., :7], (human[..., :7] - mean) / std)
    past = torch.randn(4, 15, 11)
    assert torch.equal(n.normalize_past(past)[..., 10], past[..., 10])
    future = torch.randn(2, 25, 10)
    torch.testing.assert_close(n.denormalize_future(n.normalize_future(future)), future)
    assert n.normalize_future(future).dtype == torch.float32
    with pytest.raises(ValueError, match="at least 10"):
        n.normalize_future(torch.zeros(3, 9))
