"""Statistics of the studies package, checked against the paper's own numbers and by hand."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import stats as sps

from studies import stats
from studies.power import PAPER_MOOD, PAPER_OPERATOR, power


def test_paper_operator_recognition_44_of_80():
    # The paper: 44 of 80 trials correct. Exact two-sided binomial test against 0.5 (scipy's binomtest,
    # which sums the probabilities of outcomes no more likely than the observed one).
    r = stats.proportion(44, 80, 0.5)
    assert r.p_value == pytest.approx(0.43404, abs=1e-4)
    assert r.p_value == pytest.approx(sps.binomtest(44, 80, 0.5).pvalue)
    # Exact (Clopper-Pearson) 95% interval.
    assert r.ci[0] == pytest.approx(0.4347, abs=5e-4)
    assert r.ci[1] == pytest.approx(0.6615, abs=5e-4)
    lo, hi = sps.binomtest(44, 80).proportion_ci(method="exact")
    assert r.ci == pytest.approx((lo, hi))


def test_tost_says_equivalent_only_within_the_margin():
    wide = stats.tost_binomial(44, 80, margin=0.15)
    assert wide.equivalent and wide.p_value == pytest.approx(0.0411, abs=5e-4)
    assert wide.ci[0] > 0.35 and wide.ci[1] < 0.65  # the matching 90% interval lies inside the margin
    narrow = stats.tost_binomial(44, 80, margin=0.10)
    assert not narrow.equivalent  # "not significant" is not "indistinguishable"
    assert not stats.tost_binomial(80, 80, margin=0.15).equivalent


def test_holm_matches_a_hand_computation_and_keeps_nan_out():
    # sorted p: 0.01, 0.02, 0.04 -> 0.03, 0.04, 0.04 (monotone)
    assert stats.holm([0.04, 0.01, 0.02]) == pytest.approx([0.04, 0.03, 0.04])
    out = stats.holm([0.01, float("nan"), 0.04])
    assert out[0] == pytest.approx(0.02) and np.isnan(out[1]) and out[2] == pytest.approx(0.04)


def test_kappa_independence_likert_and_bootstrap():
    assert stats.kappa(np.diag([5, 5, 5]))["kappa"] == pytest.approx(1.0)
    assert stats.kappa(np.array([[22, 18], [18, 22]]))["kappa"] == pytest.approx(0.1)
    two = stats.independence(np.array([[22, 18], [18, 22]]))
    assert two["test"] == "Fisher's exact test"
    assert two["p_value"] == pytest.approx(sps.fisher_exact([[22, 18], [18, 22]]).pvalue)
    big = stats.independence(np.diag([10, 10, 10]))
    assert "chi-square" in big["test"] and big["p_value"] < 0.01
    lk = stats.likert([5] * 18 + [4] * 2, neutral=3)  # like the paper's "engaging": mean 4.9, SD 0.3
    assert lk["median"] == 5 and lk["mean"] == pytest.approx(4.9) and lk["sd"] == pytest.approx(0.308, abs=1e-3)
    assert lk["wilcoxon"]["p_value"] < 0.001
    assert stats.likert([3, 3, 3], 3)["wilcoxon"]["p_value"] == 1.0
    lo, hi = stats.cluster_bootstrap([4, 0, 4, 0, 4, 0], [4] * 6, seed=1, n_resamples=999)
    assert lo < 0.5 < hi and hi - lo > 0.4  # clustered answers: much wider than the naive interval
    assert stats.cluster_bootstrap([2, 2], [4, 4]) == (0.5, 0.5)


def test_power_from_the_paper_matrices():
    mood = power(PAPER_MOOD, [4, 20], sims=200, seed=0)
    assert mood[0].power_all_classes < 0.5 < mood[1].power_all_classes
    op = power(PAPER_OPERATOR, [20], repeats=2, sims=200, margin=0.15, seed=0)[0]
    assert op.trials == 80 and 0.3 < op.power_equivalence < 0.8 and op.power_overall < 0.3
    with pytest.raises(ValueError):
        power([[1, 0]], [5])


def test_vectorized_holm_criterion_matches_statsmodels():
    from statsmodels.stats.multitest import multipletests

    from studies.power import holm_rejects_all

    rng = np.random.default_rng(0)
    p = rng.uniform(0, 0.06, size=(10, 4)) ** rng.uniform(1, 2, size=(10, 1))
    ref = np.array([multipletests(row, alpha=0.05, method="holm")[0].all() for row in p])
    assert ref.any() and not ref.all()
    assert (holm_rejects_all(p, 0.05) == ref).all()
