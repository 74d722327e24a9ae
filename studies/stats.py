"""The statistics of a recognition study, each from scipy or statsmodels (docs/studies.md says why).

* proportions: exact Clopper-Pearson intervals (``proportion_confint(method="beta")``);
* against chance: exact binomial tests (``scipy.stats.binomtest``, two-sided), Holm-corrected across
  classes (``multipletests(method="holm")``);
* agreement: Cohen's kappa with its asymptotic interval (``statsmodels...cohens_kappa``);
* independence of shown and answered: Fisher's exact test for 2x2 tables, otherwise a chi-square test
  whose p-value comes from a permutation distribution when expected counts are small;
* equivalence (operator recognition): two one-sided exact binomial tests (TOST) against 0.5 -+ margin;
* Likert items: median, IQR, mean, SD and a Wilcoxon signed-rank test against the neutral point;
* dependence: every test above treats trials as independent, but one participant gives several
  answers; :func:`cluster_bootstrap` resamples participants (``scipy.stats.bootstrap``, paired).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy import stats
from statsmodels.stats.inter_rater import cohens_kappa
from statsmodels.stats.multitest import multipletests
from statsmodels.stats.proportion import proportion_confint


@dataclass(frozen=True)
class Proportion:
    """``k`` of ``n`` with an exact interval and an exact two-sided binomial test against ``p0``."""

    k: int
    n: int
    p: float
    ci: tuple[float, float]
    p0: float
    p_value: float

    def to_dict(self) -> dict:
        return asdict(self)


def proportion(k: int, n: int, p0: float, alpha: float = 0.05, alternative: str = "two-sided") -> Proportion:
    if n < 1:
        return Proportion(k, n, float("nan"), (float("nan"), float("nan")), p0, float("nan"))
    lo, hi = proportion_confint(k, n, alpha=alpha, method="beta")
    p_value = stats.binomtest(k, n, p0, alternative=alternative).pvalue
    return Proportion(int(k), int(n), k / n, (float(lo), float(hi)), float(p0), float(p_value))


def holm(p_values: Sequence[float], alpha: float = 0.05) -> list[float]:
    """Holm-adjusted p-values (nan entries are kept out of the family and stay nan)."""
    p = np.asarray(p_values, dtype=float)
    ok = ~np.isnan(p)
    out = np.full(p.shape, np.nan)
    if ok.any():
        out[ok] = multipletests(p[ok], alpha=alpha, method="holm")[1]
    return [float(x) for x in out]


@dataclass(frozen=True)
class Equivalence:
    """Binomial TOST: H0 accuracy <= p0 - margin or >= p0 + margin; equivalent when p < alpha."""

    k: int
    n: int
    p0: float
    margin: float
    alpha: float
    p_lower: float
    p_upper: float
    p_value: float
    ci: tuple[float, float]
    equivalent: bool

    def to_dict(self) -> dict:
        return asdict(self)


def tost_binomial(k: int, n: int, margin: float, p0: float = 0.5, alpha: float = 0.05) -> Equivalence:
    """Two one-sided exact binomial tests; ``ci`` is the matching (1 - 2 alpha) Clopper-Pearson interval."""
    lo_bound, hi_bound = p0 - margin, p0 + margin
    p_lower = stats.binomtest(k, n, lo_bound, alternative="greater").pvalue
    p_upper = stats.binomtest(k, n, hi_bound, alternative="less").pvalue
    lo, hi = proportion_confint(k, n, alpha=2 * alpha, method="beta")
    p = max(p_lower, p_upper)
    return Equivalence(int(k), int(n), p0, margin, alpha, float(p_lower), float(p_upper), float(p),
                       (float(lo), float(hi)), bool(p < alpha))


def kappa(table: np.ndarray) -> dict:
    """Cohen's kappa of a square shown x answered count table, with its 95% interval."""
    table = np.asarray(table, dtype=float)
    if table.sum() == 0:
        return {"kappa": float("nan"), "ci": [float("nan"), float("nan")]}
    with warnings.catch_warnings():  # its z statistic divides by zero on degenerate tables; unused here
        warnings.simplefilter("ignore", RuntimeWarning)
        r = cohens_kappa(table)
    # the asymptotic interval can leave [-1, 1] near perfect agreement; kappa cannot
    return {"kappa": float(r.kappa), "ci": [max(-1.0, float(r.kappa_low)), min(1.0, float(r.kappa_upp))]}


def independence(table: np.ndarray, seed: int = 0) -> dict:
    """Is the answer independent of what was shown? Rows/columns that are all zero are dropped."""
    t = np.asarray(table, dtype=np.int64)
    t = t[t.sum(1) > 0][:, t.sum(0) > 0]
    if t.shape[0] < 2 or t.shape[1] < 2:
        return {"test": "none", "p_value": float("nan"), "note": "fewer than two shown or answered classes"}
    if t.shape == (2, 2):
        res = stats.fisher_exact(t)
        return {"test": "Fisher's exact test", "p_value": float(res.pvalue), "odds_ratio": float(res.statistic)}
    expected = stats.contingency.expected_freq(t)
    if expected.min() < 5:
        res = stats.chi2_contingency(t, correction=False, method=stats.PermutationMethod(n_resamples=1999,
                                                        rng=np.random.default_rng(seed)))
        name = "chi-square test, permutation p-value (expected counts < 5)"
    else:
        res = stats.chi2_contingency(t)
        name = "chi-square test"
    return {"test": name, "p_value": float(res.pvalue), "statistic": float(res.statistic), "dof": int((t.shape[0] - 1) * (t.shape[1] - 1)),
            "min_expected": float(expected.min())}


def likert(scores: Sequence[int], neutral: float) -> dict:
    x = np.asarray(scores, dtype=float)
    if x.size == 0:
        return {"n": 0}
    q1, med, q3 = np.percentile(x, [25, 50, 75])
    d = x - neutral
    if np.all(d == 0):
        w = {"statistic": float("nan"), "p_value": 1.0, "note": "every answer is neutral"}
    else:
        r = stats.wilcoxon(d, zero_method="wilcox")
        w = {"statistic": float(r.statistic), "p_value": float(r.pvalue)}
    return {"n": int(x.size), "median": float(med), "iqr": [float(q1), float(q3)], "mean": float(x.mean()),
            "sd": float(x.std(ddof=1)) if x.size > 1 else float("nan"), "neutral": neutral,
            "wilcoxon": {"test": "Wilcoxon signed-rank vs neutral (zeros dropped)", **w}}


def cluster_bootstrap(correct: Sequence[int], total: Sequence[int], seed: int = 0, n_resamples: int = 4999,
                      alpha: float = 0.05) -> tuple[float, float]:
    """Percentile interval of pooled accuracy, resampling participants (``correct[i]`` of ``total[i]``)."""
    c, n = np.asarray(correct, dtype=float), np.asarray(total, dtype=float)
    if len(c) < 2:
        return (float("nan"), float("nan"))
    if np.all(c / n == c[0] / n[0]):
        v = float(c.sum() / n.sum())
        return (v, v)

    def pooled(cs: np.ndarray, ns: np.ndarray, axis: int = -1) -> np.ndarray:
        return cs.sum(axis=axis) / ns.sum(axis=axis)

    r = stats.bootstrap((c, n), pooled, paired=True, vectorized=True, n_resamples=n_resamples,
                        confidence_level=1 - alpha, method="percentile", rng=np.random.default_rng(seed))
    return (float(r.confidence_interval.low), float(r.confidence_interval.high))


def mean_ci(values: Sequence[float], seed: int = 0, n_resamples: int = 4999,
            alpha: float = 0.05) -> tuple[float, float]:
    """Percentile bootstrap interval of the mean of ``values`` (independent units: episodes, say); the value
    itself when all are equal, nan for fewer than 2."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        return (float("nan"), float("nan"))
    if np.all(x == x[0]):
        return (float(x[0]), float(x[0]))
    r = stats.bootstrap((x,), np.mean, vectorized=True, n_resamples=n_resamples, confidence_level=1 - alpha,
                        method="percentile", rng=np.random.default_rng(seed))
    return (float(r.confidence_interval.low), float(r.confidence_interval.high))
