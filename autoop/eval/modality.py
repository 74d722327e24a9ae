"""Matched situations and how many modes the commands have in them (issue 18, docs/evaluation.md).

A *matched situation* is a class of states in which the same kind of reaction is asked for, defined by
what the operator sees in the robot-heading frame (x ahead, y left, metres) and by the mood's scripted
policy (:data:`autoop.hri.operator.POLICIES`):

* ``ahead-far`` (moods with a preferred distance): the person within 0.1 rad of straight ahead and 0.5-2.0 m
  beyond the preferred distance, so the operator closes in. The channels read are ``walk.yaw_rate`` and
  ``walk.vy``.
* ``close-turn-away`` (moods that flee): the person nearer than the flee distance and 0.05-0.95 rad off the
  front. The channel read is ``walk.yaw_rate`` times the sign of the person's bearing: < 0 turns the short
  way (away from the person's side), > 0 the long way. A population of operators splits here.

The statistics describe a sample of stick values (normalized, -1..1): the minority sign's share among the
values beyond +-0.3, Sarle's bimodality coefficient, the BIC gain of the best 2- or 3-component Gaussian
mixture over one component, and, for mode averaging, the share of values that fall *between* the modes of
a reference sample (the operator's labels): a deterministic model trained on two reactions predicts their
mean, which lies there.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

#: Situation name -> the channels read in it (a "x sign(bearing)" suffix: multiplied by the bearing's sign).
SITUATIONS: dict[str, tuple[str, ...]] = {
    "ahead-far": ("walk.yaw_rate", "walk.vy"),
    "close-turn-away": ("walk.yaw_rate x sign(bearing)",),
}

#: Below this |stick| a value counts as neither sign (the minority-sign share ignores it).
SIGN_DEADBAND = 0.3


def matched_situation(mood: str, x: float, y: float) -> str | None:
    """The matched situation of a person at ``(x, y)`` (m, robot-heading frame) for ``mood``, or None."""
    from autoop.hri.operator import POLICIES

    pol = POLICIES[mood]
    dist, bearing = math.hypot(x, y), math.atan2(y, x)
    if pol.distance is not None and abs(bearing) < 0.1 and 0.5 <= dist - pol.distance <= 2.0:
        return "ahead-far"
    if pol.flee_distance is not None and dist < pol.flee_distance and 0.05 <= abs(bearing) <= 0.95:
        return "close-turn-away"
    return None


def channel_value(channel: str, axes: np.ndarray, bearing: float | np.ndarray) -> np.ndarray:
    """The value of a situation's ``channel`` from stick ``axes`` (..., 10), with the person's bearing (rad)."""
    from interface import channel_index

    name, signed, _ = channel.partition(" x sign(bearing)")
    v = np.asarray(axes)[..., channel_index(name)]
    return v * np.sign(bearing) if signed else v


@dataclass(frozen=True)
class Modality:
    """How many modes a sample of stick values has.

    Attributes:
        n: values.
        minority_sign: share of the minority sign among the values beyond +-:data:`SIGN_DEADBAND` (0: one
            direction only, 0.5: both equally; NaN with none beyond it).
        bimodality: Sarle's bimodality coefficient (> 0.555 suggests more than one mode; NaN under 10 values).
        dbic: BIC gain per value of the best 2- or 3-component Gaussian mixture over one component (> 0:
            more than one component explains the values better); NaN under 10 values.
        components: the number of components with the lowest BIC (1, 2 or 3).
    """

    n: int
    minority_sign: float
    bimodality: float
    dbic: float
    components: int


def modality(x: np.ndarray, seed: int = 0) -> Modality:
    """:class:`Modality` of the 1-D sample ``x``. Mixture components narrower than 0.1 stick units
    (``reg_covar`` 0.01) are not counted as modes, so a dead zone's spike at 0 and the noise are not.
    Values of one episode are correlated: the BIC gain is a description, not a test."""
    from scipy.stats import kurtosis, skew
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.mixture import GaussianMixture

    x = np.asarray(x, dtype=np.float64).ravel()
    if not np.all(np.isfinite(x)):
        raise ValueError(f"modality: {int(np.sum(~np.isfinite(x)))} of {x.size} values are not finite")
    n = x.size
    big = x[np.abs(x) > SIGN_DEADBAND]
    minority = float(min((big > 0).sum(), (big < 0).sum()) / big.size) if big.size else float("nan")
    if n < 10 or np.std(x) < 1e-9:
        return Modality(n, minority, float("nan"), float("nan"), 1)
    g, k = skew(x), kurtosis(x)  # excess kurtosis
    bc = float((g**2 + 1) / (k + 3 * (n - 1) ** 2 / ((n - 2) * (n - 3))))
    with warnings.catch_warnings():  # fewer distinct values than components: that fit's BIC says so
        warnings.simplefilter("ignore", ConvergenceWarning)
        bics = [GaussianMixture(c, reg_covar=0.01, random_state=seed, n_init=2).fit(x[:, None]).bic(x[:, None])
                for c in (1, 2, 3)]
    return Modality(n, minority, bc, float((bics[0] - min(bics)) / n), int(np.argmin(bics)) + 1)


def mode_gap(reference: np.ndarray, seed: int = 0) -> tuple[float, float] | None:
    """The interval between the two modes of ``reference`` (e.g. the operator's labels): a 2-component
    Gaussian mixture's means ``m1 < m2`` with standard deviations ``s1, s2`` give ``(m1 + 2 s1, m2 - 2 s2)``,
    which holds about 2 % of each mode's own values.
    None when that interval is empty (the modes overlap) or ``reference`` has under 10 values."""
    from sklearn.mixture import GaussianMixture

    x = np.asarray(reference, dtype=np.float64).ravel()
    if x.size < 10 or np.std(x) < 1e-9:
        return None
    gm = GaussianMixture(2, reg_covar=0.01, random_state=seed, n_init=2).fit(x[:, None])
    order = np.argsort(gm.means_.ravel())
    m = gm.means_.ravel()[order]
    s = np.sqrt(gm.covariances_.ravel()[order])
    lo, hi = m[0] + 2 * s[0], m[1] - 2 * s[1]
    return (float(lo), float(hi)) if lo < hi else None


def share_between(x: np.ndarray, gap: tuple[float, float] | None) -> float:
    """Share of ``x`` inside ``gap`` (open interval); NaN without a gap."""
    if gap is None:
        return float("nan")
    x = np.asarray(x, dtype=np.float64).ravel()
    return float(np.mean((x > gap[0]) & (x < gap[1]))) if x.size else float("nan")


def situation_windows(human_last: np.ndarray, mood: np.ndarray, walking: np.ndarray) -> dict[str, np.ndarray]:
    """Indices of the training-style windows in each matched situation.

    Args:
        human_last: ``(S, 8)`` the last past frame of each window's human rows (x, y in the robot-heading
            frame, m, at 0 and 1; the tracked flag at 7: ``autoop.model.inputs.human_rows``).
        mood: ``(S,)`` mood indices (:data:`interface.MOODS`).
        walking: ``(S,)`` bool, the window's mode label is walk (the channels are read while walking).

    Returns:
        ``{situation: indices}`` for every situation of :data:`SITUATIONS` (possibly empty arrays).
    """
    from interface import MOODS

    h = np.asarray(human_last)
    out: dict[str, list[int]] = {s: [] for s in SITUATIONS}
    for i in np.flatnonzero((h[:, 7] == 1) & np.asarray(walking, bool)):
        sit = matched_situation(MOODS[int(mood[i])], float(h[i, 0]), float(h[i, 1]))
        if sit is not None:
            out[sit].append(int(i))
    return {s: np.asarray(v, dtype=np.int64) for s, v in out.items()}
