"""Power analysis with virtual participants drawn from a target confusion matrix.

Each virtual participant answers every shown condition ``repeats`` times, drawing the answer from that
condition's row of the target matrix. For each number of participants, ``sims`` simulated studies are
analysed with the same tests as a real one; power is the fraction that reach the criterion.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats as sps

from studies.stats import tost_binomial

#: Table IV of the paper (rows: shown happy, sad, angry, shy; columns: answered, same order).
PAPER_MOOD_LABELS: tuple[str, ...] = ("happy", "sad", "angry", "shy")
PAPER_MOOD: tuple[tuple[float, ...], ...] = (
    (0.74, 0.00, 0.11, 0.16), (0.00, 0.74, 0.05, 0.21), (0.26, 0.00, 0.74, 0.00), (0.05, 0.11, 0.16, 0.68))
#: Table III of the paper (rows: shown operator, model; columns: answered operator, model).
PAPER_OPERATOR_LABELS: tuple[str, ...] = ("operator", "model")
PAPER_OPERATOR: tuple[tuple[float, ...], ...] = ((0.55, 0.45), (0.46, 0.54))


def holm_rejects_all(p: np.ndarray, alpha: float) -> np.ndarray:
    """Whether Holm's procedure rejects every hypothesis of each row of ``p`` (sims x K).

    Holm rejects all K exactly when the i-th smallest p-value is below alpha / (K - i + 1) for every i;
    vectorized because ``multipletests`` runs a garbage collection per call (0.2 s each in a busy
    process). :func:`tests.test_studies_stats` checks it against ``multipletests``.
    """
    p = np.sort(np.asarray(p, dtype=float), axis=1)
    k = p.shape[1]
    return np.all(p <= alpha / (k - np.arange(k)), axis=1)


@dataclass(frozen=True)
class PowerRow:
    participants: int
    trials: int
    power_all_classes: float
    power_overall: float
    power_equivalence: float | None


def _normalize(target: np.ndarray) -> np.ndarray:
    t = np.asarray(target, dtype=float)
    if t.ndim != 2 or t.shape[0] != t.shape[1] or (t < 0).any():
        raise ValueError("the target must be a square matrix of non-negative rates")
    s = t.sum(1, keepdims=True)
    if (s <= 0).any():
        raise ValueError("every row of the target needs a positive sum")
    return t / s


def power(target: Sequence[Sequence[float]], participants: Sequence[int], repeats: int = 1, sims: int = 2000,
          alpha: float = 0.05, margin: float | None = None, seed: int = 0) -> list[PowerRow]:
    """Per number of participants: the probability that (a) every class is recognised above chance
    (exact two-sided binomial tests, Holm), (b) pooled accuracy is above chance, (c) with ``margin``,
    pooled accuracy is shown equivalent to chance (binomial TOST)."""
    t = _normalize(np.asarray(target))
    k = len(t)
    chance = 1.0 / k
    rng = np.random.default_rng(seed)
    out = []
    for n_people in participants:
        n = n_people * repeats
        counts = np.stack([rng.multinomial(n, t[i], size=sims) for i in range(k)], axis=1)  # sims x k x k
        diag = counts[:, np.arange(k), np.arange(k)]
        p_class = np.array([sps.binomtest(x, n, chance).pvalue for x in range(n + 1)])
        all_ok = holm_rejects_all(p_class[diag], alpha) & np.all(diag > n * chance, axis=1)
        total = diag.sum(1)
        big_n = n * k
        p_all = np.array([sps.binomtest(x, big_n, chance).pvalue for x in range(big_n + 1)])
        overall = (p_all[total] < alpha) & (total > big_n * chance)
        eq = None
        if margin is not None:
            equiv = np.array([tost_binomial(x, big_n, margin, chance, alpha).equivalent for x in range(big_n + 1)])
            eq = float(equiv[total].mean())
        out.append(PowerRow(int(n_people), int(big_n), float(all_ok.mean()), float(overall.mean()), eq))
    return out
