"""Scripted observers: a mood observer and an operator-vs-model discriminator, both scikit-learn
logistic regressions on standardized :mod:`studies.features` (linear on purpose: an observer that sees a
handful of summary cues, not a detector of simulator artefacts).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import StratifiedGroupKFold, cross_val_predict
from sklearn.pipeline import Pipeline, make_pipeline
from sklearn.preprocessing import StandardScaler

from studies.features import BODY_FEATURE_NAMES, FEATURE_NAMES, FEATURE_SETS, Motion, feature_matrix


@dataclass(frozen=True)
class ObserverConfig:
    """``c``: inverse L2 strength; ``folds``: grouped cross-validation folds; ``seed`` for the folds;
    ``features``: a key of :data:`~studies.features.FEATURE_SETS` (used by the discriminator)."""

    c: float = 0.5
    folds: int = 4
    seed: int = 0
    features: str = "all"


def _pipeline(cfg: ObserverConfig) -> Pipeline:
    return make_pipeline(StandardScaler(), LogisticRegression(C=cfg.c, max_iter=5000))


def _folds(labels: Sequence[str], groups: Sequence[object], cfg: ObserverConfig) -> StratifiedGroupKFold:
    if len(set(groups)) < 2:
        raise ValueError(f"grouped cross-validation holds each group (a recording or replayed human motion) out "
                         f"as a whole and needs at least 2 groups; got {len(set(groups))}")
    n_groups = min(len({g for g, lab in zip(groups, labels) if lab == c}) for c in set(labels))
    k = max(2, min(cfg.folds, n_groups))
    windows = {c: list(labels).count(c) for c in sorted(set(labels))}
    if all(n < k for n in windows.values()):  # sklearn's raw "n_splits=2 cannot be greater than ..." otherwise
        raise ValueError(f"grouped cross-validation in {k} folds needs a label with at least {k} windows; every "
                         f"label has fewer ({', '.join(f'{c}: {n}' for c, n in windows.items())}): record longer "
                         f"or more episodes")
    return StratifiedGroupKFold(n_splits=k, shuffle=True, random_state=cfg.seed)


@dataclass(frozen=True, eq=False)
class MoodObserver:
    """Trained on labelled motions; ``cv_accuracy`` is its grouped cross-validated accuracy there."""

    labels: tuple[str, ...]
    model: Pipeline
    cv_accuracy: float
    windows: int

    def predict(self, motions: Sequence[Motion]) -> list[str]:
        return [str(x) for x in self.model.predict(feature_matrix(list(motions)))]

    def predict_proba(self, motions: Sequence[Motion]) -> np.ndarray:
        """``(n, len(labels))`` in :attr:`labels` order."""
        p = self.model.predict_proba(feature_matrix(list(motions)))
        order = [list(self.model.classes_).index(lab) for lab in self.labels]
        return p[:, order]


def train_mood_observer(motions: Sequence[Motion], labels: Sequence[str], groups: Sequence[object],
                        cfg: ObserverConfig = ObserverConfig()) -> MoodObserver:
    """Fit on windows ``motions`` labelled by mood; ``groups`` (the episode of each window) keep windows of
    one episode in one cross-validation fold."""
    if len(set(labels)) < 2:
        raise ValueError("a mood observer needs at least two moods")
    x = feature_matrix(list(motions))
    y = np.asarray(labels)
    pred = cross_val_predict(_pipeline(cfg), x, y, groups=groups, cv=_folds(labels, groups, cfg))
    model = _pipeline(cfg).fit(x, y)
    return MoodObserver(tuple(sorted(set(labels), key=list(labels).index)), model, float(np.mean(pred == y)), len(y))


@dataclass(frozen=True)
class TwoSample:
    """Out-of-fold probabilities that each window is class ``b`` (classifier two-sample test)."""

    prob_b: np.ndarray
    is_b: np.ndarray
    groups: tuple
    correct: int
    n: int
    cues: tuple[tuple[str, float], ...] = ()

    @property
    def accuracy(self) -> float:
        return self.correct / self.n if self.n else float("nan")

    def by_group(self) -> tuple[list, list[int], list[int]]:
        """The groups (sorted by their text) and, per group, its windows answered right and in all."""
        per: dict[object, list[int]] = {}
        for g, p, b in zip(self.groups, self.prob_b, self.is_b):
            c = per.setdefault(g, [0, 0])
            c[0] += int((p > 0.5) == b)
            c[1] += 1
        groups = sorted(per, key=str)
        return groups, [per[g][0] for g in groups], [per[g][1] for g in groups]


def two_sample(a: Sequence[Motion], b: Sequence[Motion], groups_a: Sequence[object], groups_b: Sequence[object],
               cfg: ObserverConfig = ObserverConfig()) -> TwoSample:
    """Classifier two-sample test: can a classifier tell windows ``a`` from ``b`` on held-out groups?

    Groups are the replayed human motions: windows of one episode (either policy) are held out together,
    so the classifier never sees the human motion it is tested on.
    """
    if cfg.features not in FEATURE_SETS:
        raise ValueError(f"unknown feature set {cfg.features!r}; known: {', '.join(FEATURE_SETS)}")
    names = FEATURE_SETS[cfg.features]
    body = any(n in BODY_FEATURE_NAMES for n in names)  # the executed posture: motions with head poses
    columns = (*FEATURE_NAMES, *BODY_FEATURE_NAMES) if body else FEATURE_NAMES
    x = feature_matrix(list(a) + list(b), body)[:, [columns.index(n) for n in names]]
    y = np.array([0] * len(a) + [1] * len(b))
    groups = list(groups_a) + list(groups_b)
    labels = ["a" if v == 0 else "b" for v in y]
    prob = cross_val_predict(_pipeline(cfg), x, y, groups=groups, cv=_folds(labels, groups, cfg),
                             method="predict_proba")[:, 1]
    correct = int(np.sum((prob > 0.5) == (y == 1)))
    coef = _pipeline(cfg).fit(x, y)[-1].coef_[0]  # on standardized features: comparable magnitudes
    top = np.argsort(-np.abs(coef))[:5]
    cues = tuple((names[i], round(float(coef[i]), 3)) for i in top)
    return TwoSample(prob, y == 1, tuple(groups), correct, len(y), cues)


def crossfit_mood_predictions(reference: Sequence[Motion], labels: Sequence[str], groups: Sequence[object],
                              others: dict[str, tuple[Sequence[Motion], Sequence[object]]],
                              cfg: ObserverConfig = ObserverConfig()) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Mood predictions for ``reference`` windows (out of fold) and for each of ``others``, cross-fitted by
    group: the observer that answers a window of group ``g`` (a replayed human motion) was trained on the
    reference windows of the other groups only. ``others[name] = (windows, groups)``; a window whose group is
    not among the reference groups is answered by the observer trained on every reference window.

    Use: the operator's rollouts are the reference (their own mood recognition, out of fold) and a model's
    rollouts on the same human motions are answered by observers that never saw those motions.
    """
    if len(set(labels)) < 2:
        raise ValueError("a mood observer needs at least two moods")
    x = feature_matrix(list(reference))
    y = np.asarray(labels)
    g = np.asarray(groups, dtype=object)
    ref_pred = np.empty(len(y), dtype=object)
    other_x = {k: (feature_matrix(list(m)) if len(m) else np.zeros((0, x.shape[1])), np.asarray(gs, dtype=object))
               for k, (m, gs) in others.items()}
    other_pred = {k: np.empty(len(v[1]), dtype=object) for k, v in other_x.items()}
    for train, test in _folds(list(y), list(g), cfg).split(x, y, g):
        model = _pipeline(cfg).fit(x[train], y[train])
        ref_pred[test] = model.predict(x[test])
        held = set(g[test].tolist())
        for k, (ox, og) in other_x.items():
            mask = np.array([v in held for v in og], dtype=bool)
            if mask.any():
                other_pred[k][mask] = model.predict(ox[mask])
    full = _pipeline(cfg).fit(x, y)
    for k, (ox, _og) in other_x.items():
        left = np.array([v is None for v in other_pred[k]], dtype=bool)
        if left.any():
            other_pred[k][left] = full.predict(ox[left])
    return ref_pred.astype(str), {k: v.astype(str) for k, v in other_pred.items()}
