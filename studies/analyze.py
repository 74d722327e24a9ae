"""Analysis of a study directory: per block a confusion matrix and its tests, per item Likert statistics.

Real and simulated studies are analysed the same way (their sheets have one format). The result is a
JSON-ready dict; :mod:`studies.report` turns it into words and pictures.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from studies import stats
from studies.protocol import OPERATOR_RECOGNITION, Block
from studies.sheets import Response, Study, load_study

DEPENDENCE_NOTE = ("Each participant answers several trials, so trials are not independent; the binomial "
                   "tests and exact intervals treat them as if they were. The participant-clustered bootstrap "
                   "interval resamples whole participants and is the honest one when they differ.")


def confusion(block: Block, responses: list[Response]) -> np.ndarray:
    """Counts: rows are the shown condition (in label order), columns the answer."""
    labels = list(block.labels)
    m = np.zeros((len(labels), len(labels)), dtype=np.int64)
    for r in responses:
        m[labels.index(r.condition), labels.index(r.response)] += 1
    return m


def analyze_block(block: Block, responses: list[Response], alpha: float = 0.05, seed: int = 0) -> dict:
    labels = list(block.labels)
    shown = [lab for lab in labels if lab in block.conditions]
    m = confusion(block, responses)
    n = int(m.sum())
    correct = int(np.trace(m))
    chance = 1.0 / len(labels)
    rows = m.sum(1, keepdims=True)
    with np.errstate(invalid="ignore", divide="ignore"):
        pct = np.where(rows > 0, m / np.maximum(rows, 1), np.nan)
    per_class = {}
    for i, lab in enumerate(labels):
        if lab in shown:
            per_class[lab] = stats.proportion(int(m[i, i]), int(m[i].sum()), chance, alpha).to_dict()
    adjusted = stats.holm([c["p_value"] for c in per_class.values()], alpha)
    for c, p in zip(per_class.values(), adjusted):
        c["p_holm"] = p
    by_person: dict[str, list[int]] = {}
    for r in responses:
        by_person.setdefault(r.participant, [0, 0])
        by_person[r.participant][0] += int(r.response == r.condition)
        by_person[r.participant][1] += 1
    people = sorted(by_person)
    out = {
        "kind": block.kind, "labels": labels, "counts": m.tolist(),
        "row_fractions": [[None if np.isnan(x) else float(x) for x in row] for row in pct],
        "trials": n, "participants": len(people), "chance": chance,
        "accuracy": stats.proportion(correct, n, chance, alpha).to_dict() if n else None,
        "per_class": per_class, "kappa": stats.kappa(m), "independence": stats.independence(m, seed),
        "bootstrap_ci": list(stats.cluster_bootstrap([by_person[p][0] for p in people],
                                                     [by_person[p][1] for p in people], seed, alpha=alpha)),
        "alpha": alpha, "tests": "exact binomial, two-sided, against chance; Holm across shown classes",
        "note": DEPENDENCE_NOTE,
    }
    if block.kind == OPERATOR_RECOGNITION and n:
        out["equivalence"] = stats.tost_binomial(correct, n, block.equivalence_margin, 0.5, alpha).to_dict()
    return out


def analyze(study: Study, alpha: float = 0.05, seed: int = 0) -> dict:
    blocks = {}
    for b in study.protocol.blocks:
        blocks[b.id] = analyze_block(b, [r for r in study.responses if r.block == b.id], alpha, seed)
    questions = {}
    for q in study.protocol.questions:
        scores = [a.score for a in study.answers if a.item == q.id]
        questions[q.id] = {"text": q.text, "scale": q.scale, **stats.likert(scores, q.neutral)}
    scheduled = len(study.schedule.trials)
    return {"study": study.protocol.name, "dir": str(study.root), "participants": len(study.schedule.participants),
            "responses": len(study.responses), "scheduled_trials": scheduled,
            "complete": len(study.responses) == scheduled, "blocks": blocks, "questionnaire": questions,
            "sources": sorted({r.source for r in study.responses if r.source}),
            "simulation": study.meta.get("simulation")}


def analyze_dir(root: str | Path, alpha: float = 0.05, seed: int = 0) -> dict:
    return analyze(load_study(root), alpha, seed)
