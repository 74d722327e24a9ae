"""The fidelity benchmark's statistics: per mood and scenario, paired model - operator differences with
bootstrap intervals over episodes, the trivial reference, the worst seed, the observers, the targets.

Units of analysis are the episodes (replayed human motions): a policy's value on an episode is its mean
over the evaluation seeds (and, for a recipe, over the checkpoints of its training seeds); intervals are
percentile bootstraps over episodes of the paired per-episode differences (:func:`studies.stats.mean_ci`).
The spread over training seeds is reported beside them (per-checkpoint means, their SD, min and max).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace
from typing import Any

import numpy as np

from autoop.eval.evaluate import SCRIPTED
from autoop.eval.fidelity import STAND_STILL, FidelityRun
from autoop.hri.scenarios import TRAINING

#: Metrics compared, in report order.
METRICS: tuple[str, ...] = ("fae_deg", "te_m", "msd", "walk_fraction", "mode_switches_per_min",
                            "behaviors_per_min", "fell")
#: Observer windows, s: the mood observer's (a study trial's length) and the discriminator's.
MOOD_WINDOW_S: float = 20.0
DISCRIMINATOR_WINDOW_S: float = 10.0
#: The issue's targets (docs/fidelity.md): absolute limits on model - operator, relative limits on rates.
TARGETS: dict[str, tuple[str, float]] = {
    "fae_deg": ("abs", 5.0), "te_m": ("abs", 0.1), "walk_fraction": ("abs", 0.1),
    "mode_switches_per_min": ("rel", 0.3), "behaviors_per_min": ("rel", 0.3),
}
MOOD_RECOGNITION_GAP: float = 0.05
DISCRIMINATOR_MAX: float = 0.65
EQUIVALENCE_MARGIN: float = 0.15


def per_episode(rows: Sequence[dict], policy: str | Sequence[str], metric: str) -> dict[int, float]:
    """episode -> mean over seeds (and over the given policies) of ``metric``."""
    policies = {policy} if isinstance(policy, str) else set(policy)
    vals: dict[int, list[float]] = {}
    for r in rows:
        if r["policy"] in policies:
            vals.setdefault(r["episode"], []).append(float(r[metric]))
    return {e: float(np.mean(v)) for e, v in vals.items()}


def mean_abs_gap_over_moods(rows: Sequence[dict], policy: str | Sequence[str], metric: str = "fae_deg") -> float:
    """One number a policy: the mean over the moods of |policy - operator| on ``metric``, each mood's
    difference taken over that mood's episodes both drove (episode ids are unique within a part). The
    signed pooled difference would cancel: sad turns away too little where default faces too little."""
    moods = list(dict.fromkeys(r["mood"] for r in rows if r["policy"] == SCRIPTED))
    op, mine = per_episode(rows, SCRIPTED, metric), per_episode(rows, policy, metric)
    mood_of = {r["episode"]: r["mood"] for r in rows if r["policy"] == SCRIPTED}
    gaps = []
    for mood in moods:
        eps = [e for e in op if mood_of[e] == mood and e in mine]
        if eps:
            gaps.append(abs(float(np.mean([mine[e] for e in eps])) - float(np.mean([op[e] for e in eps]))))
    return float(np.mean(gaps)) if gaps else float("nan")


def _behavior_rates(rows: Sequence[dict], policies: set[str]) -> dict[str, float]:
    mine = [r for r in rows if r["policy"] in policies]
    minutes = sum(r["seconds"] for r in mine) / 60.0
    counts: dict[str, int] = {}
    for r in mine:
        for b, n in r["behavior_counts"].items():
            counts[b] = counts.get(b, 0) + n
    return {b: round(n / max(minutes, 1e-9), 3) for b, n in sorted(counts.items(), key=lambda kv: -kv[1])}


def group_stats(rows: Sequence[dict], checkpoints: Sequence[str], seed: int = 0) -> dict[str, Any]:
    """The statistics of one group of rows (one embodiment and one mood or scenario); see the module
    docstring. ``checkpoints`` are the training seeds of one recipe."""
    from studies.stats import mean_ci

    out: dict[str, Any] = {"episodes": len({r["episode"] for r in rows if r["policy"] == SCRIPTED}),
                           "metrics": {}}
    for m in METRICS:
        op = per_episode(rows, SCRIPTED, m)
        stand = per_episode(rows, STAND_STILL, m)
        model = per_episode(rows, checkpoints, m)
        eps = sorted(set(op) & set(model))
        d = [model[e] - op[e] for e in eps]
        per_ck = []
        for c in checkpoints:
            mc = per_episode(rows, c, m)
            dc = [mc[e] - op[e] for e in eps if e in mc]
            per_ck.append({"checkpoint": c, "mean": float(np.mean([mc[e] for e in eps if e in mc])),
                           "diff": float(np.mean(dc)), "diff_ci": list(mean_ci(dc, seed))})
        ck_means = [p["mean"] for p in per_ck]
        entry = {
            "operator": float(np.mean([op[e] for e in eps])),
            "stand_still": float(np.mean([stand[e] for e in eps if e in stand])) if stand else float("nan"),
            "model": float(np.mean([model[e] for e in eps])),
            "model_sd_over_checkpoints": float(np.std(ck_means, ddof=1)) if len(ck_means) > 1 else 0.0,
            "model_min_checkpoint": float(min(ck_means)), "model_max_checkpoint": float(max(ck_means)),
            "diff": float(np.mean(d)), "diff_ci": list(mean_ci(d, seed)),
            "per_checkpoint": per_ck,
        }
        if m in ("fae_deg", "te_m") and stand:
            ds = [model[e] - stand[e] for e in eps]
            entry["model_minus_stand_still"] = float(np.mean(ds))
            entry["model_minus_stand_still_ci"] = list(mean_ci(ds, seed))
        out["metrics"][m] = entry
    # The worst evaluation seed (of any checkpoint): the one whose mean FAE over the group's episodes is
    # farthest from the operator's (for the operator: from its own mean over seeds). Farthest, not highest:
    # in the moods that turn away from the person a high FAE is the operator's.
    op_fae = out["metrics"]["fae_deg"]["operator"]
    worst: dict[str, Any] = {}
    for name, pols in (("model", list(checkpoints)), ("operator", [SCRIPTED])):
        per = {}
        for p in pols:
            for s in sorted({r["seed"] for r in rows if r["policy"] == p}):
                v = [r["fae_deg"] for r in rows if r["policy"] == p and r["seed"] == s]
                per[(p, s)] = float(np.mean(v))
        if per:
            (p, s), v = max(per.items(), key=lambda kv: abs(kv[1] - op_fae))
            worst[name] = {"fae_deg": v, "checkpoint": p, "seed": s, "off_operator": v - op_fae}
    out["worst_seed"] = worst
    stand = {(r["episode"]): r["fae_deg"] for r in rows if r["policy"] == STAND_STILL}
    out["worse_than_stand_still"] = {
        name: {"rollouts": sum(1 for r in rows if r["policy"] in pols and r["fae_deg"] > stand.get(r["episode"], 1e9)),
               "of": sum(1 for r in rows if r["policy"] in pols)}
        for name, pols in (("model", set(checkpoints)), ("operator", {SCRIPTED}))}
    out["falls"] = {name: {"rollouts": sum(1 for r in rows if r["policy"] in pols and r["fell"]),
                           "of": sum(1 for r in rows if r["policy"] in pols)}
                    for name, pols in (("model", set(checkpoints)), ("operator", {SCRIPTED}))}
    out["behaviors"] = {"model": _behavior_rates(rows, set(checkpoints)), "operator": _behavior_rates(rows, {SCRIPTED})}
    return out


def observers(run: FidelityRun, emb: str, checkpoints: Sequence[str], seed: int = 0,
              mood_window_s: float = MOOD_WINDOW_S, discriminator_window_s: float = DISCRIMINATOR_WINDOW_S
              ) -> dict[str, Any]:
    """Mood recognition of the operator's and the model's rollouts (cross-fitted by episode on the
    operator's rollouts, :func:`studies.observers.crossfit_mood_predictions`) and the operator-vs-model
    discriminator (:func:`studies.observers.two_sample`) per checkpoint, on the set's training part: on all
    features, on the ``motion`` set alone (root path, distance, facing, stand/walk, behaviors: without the
    commanded head, torso and gait channels), and on the ``body`` set (``motion`` and the executed posture of
    the head body and the trunk in place of the commanded channels: what a person watching sees; only when
    every rollout kept its head poses), each with its five strongest cues."""
    from autoop.eval.simulated_study import visible_channels
    from studies import stats
    from studies.features import from_rollout, windows
    from studies.observers import ObserverConfig, crossfit_mood_predictions, two_sample

    visible = visible_channels(emb)
    keys = sorted(k for k in run.rollouts if k[1] == emb and k[2] == TRAINING)

    def wins(policy: str, seconds: float) -> tuple[list, list, list]:
        ms, labels, groups = [], [], []
        for k in keys:
            if k[0] == policy:
                r = run.rollouts[k]
                w = windows(from_rollout(r, visible), seconds, seconds / 2)
                ms += w
                labels += [r.mood] * len(w)
                groups += [k[3]] * len(w)
        return ms, labels, groups

    cfg = ObserverConfig(seed=seed, folds=5)
    ref, ref_labels, ref_groups = wins(SCRIPTED, mood_window_s)
    others = {c: wins(c, mood_window_s) for c in checkpoints}
    ref_pred, other_pred = crossfit_mood_predictions(ref, ref_labels, ref_groups,
                                                     {c: (v[0], v[2]) for c, v in others.items()}, cfg)

    def per_episode_acc(pred, labels, groups) -> dict:
        acc: dict[object, list[bool]] = {}
        for p, lab, g in zip(pred, labels, groups):
            acc.setdefault(g, []).append(p == lab)
        return {g: float(np.mean(v)) for g, v in acc.items()}

    op_acc = per_episode_acc(ref_pred, ref_labels, ref_groups)
    mood: dict[str, Any] = {"window_s": mood_window_s, "operator": float(np.mean(ref_pred == np.asarray(ref_labels))),
                            "operator_windows": len(ref_labels), "per_checkpoint": []}
    gaps = []
    for c in checkpoints:
        _, labels, groups = others[c]
        pred = other_pred[c]
        acc = float(np.mean(pred == np.asarray(labels))) if len(labels) else float("nan")
        m_acc = per_episode_acc(pred, labels, groups)
        d = [m_acc[g] - op_acc[g] for g in sorted(set(m_acc) & set(op_acc), key=str)]
        by_mood = {mo: float(np.mean([p == lab for p, lab in zip(pred, labels) if lab == mo]))
                   for mo in sorted(set(labels))}
        mood["per_checkpoint"].append({"checkpoint": c, "model": acc, "gap": acc - mood["operator"],
                                       "gap_ci_by_episode": list(stats.mean_ci(d, seed)), "by_mood": by_mood})
        gaps.append(acc - mood["operator"])
    mood["model"] = float(np.mean([p["model"] for p in mood["per_checkpoint"]]))
    mood["gap"] = float(np.mean(gaps))
    mood["operator_by_mood"] = {mo: float(np.mean([p == lab for p, lab in zip(ref_pred, ref_labels) if lab == mo]))
                                for mo in sorted(set(ref_labels))}

    da, _, dga = wins(SCRIPTED, discriminator_window_s)
    disc: dict[str, Any] = {"window_s": discriminator_window_s, "per_checkpoint": []}
    # on every feature; without the commanded head/torso/gait channels (what the rest of the motion gives
    # away); and with the executed posture in their place (what a person sees; rollouts with head poses)
    sets = {"": "all", "motion_": "motion"}
    if all(run.rollouts[k].head_poses is not None for k in keys):
        sets["body_"] = "body"
    for c in checkpoints:
        db, _, dgb = wins(c, discriminator_window_s)
        entry: dict[str, Any] = {"checkpoint": c}
        for prefix, features in sets.items():
            test = two_sample(da, db, dga, dgb, replace(cfg, features=features))
            entry.update({
                f"{prefix}accuracy": test.accuracy,
                f"{prefix}ci_by_episode": list(stats.cluster_bootstrap(*test.by_group()[1:], seed)),
                f"{prefix}equivalent_to_chance": stats.tost_binomial(test.correct, test.n,
                                                                     EQUIVALENCE_MARGIN).to_dict(),
                f"{prefix}top_cues": [list(x) for x in test.cues]})
            if not prefix:
                entry["windows"] = test.n
        disc["per_checkpoint"].append(entry)
    if checkpoints:
        for prefix in sets:
            disc[f"{prefix}accuracy"] = float(np.mean([p[f"{prefix}accuracy"] for p in disc["per_checkpoint"]]))
    return {"mood_recognition": mood, "discriminator": disc}


def targets(groups: dict[str, Any], obs: dict[str, Any] | None) -> dict[str, Any]:
    """Per mood, each target of docs/fidelity.md as ``{value, limit, pass}`` (value: the mean over
    checkpoints of model - operator, or the model/operator ratio - 1 for rates), and the observers'."""
    out: dict[str, Any] = {}
    for mood, g in groups.items():
        t = {}
        for m, (kind, limit) in TARGETS.items():
            e = g["metrics"][m]
            if kind == "abs":
                v = e["diff"]
            else:
                v = e["model"] / e["operator"] - 1.0 if e["operator"] > 0 else (0.0 if e["model"] == 0 else float("inf"))
            t[m] = {"value": v, "limit": limit, "pass": bool(abs(v) <= limit)}
        f = g["falls"]
        t["falls"] = {"value": f["model"]["rollouts"] / max(f["model"]["of"], 1),
                      "limit": f["operator"]["rollouts"] / max(f["operator"]["of"], 1)}
        t["falls"]["pass"] = bool(t["falls"]["value"] <= t["falls"]["limit"])
        out[mood] = t
    if obs is not None:
        mr, dc = obs["mood_recognition"], obs["discriminator"]
        out["observers"] = {
            "mood_recognition_gap": {"value": mr["gap"], "limit": MOOD_RECOGNITION_GAP,
                                     "pass": bool(abs(mr["gap"]) <= MOOD_RECOGNITION_GAP)},
            "discriminator": {"value": dc["accuracy"], "limit": DISCRIMINATOR_MAX,
                              "pass": bool(dc["accuracy"] <= DISCRIMINATOR_MAX)},
        }
    return out


def summarize(run: FidelityRun, with_observers: bool = True, seed: int = 0, mood_window_s: float = MOOD_WINDOW_S,
              discriminator_window_s: float = DISCRIMINATOR_WINDOW_S) -> dict[str, Any]:
    """The benchmark's result document (written as ``fidelity.json``); the observers' windows are
    ``mood_window_s`` and ``discriminator_window_s`` long (s)."""
    ck = run.checkpoints
    doc: dict[str, Any] = {
        "set": {"root": run.set_root, "version": run.set_version, "set_hash": run.set_hash},
        "checkpoints": ck, "embodiments": run.embodiments, "seeds": run.seeds, "runtime": run.runtime,
        "operators": run.operators, "wall_s": run.wall_s, "embodiment": {},
    }
    for emb in run.embodiments:
        mine = [r for r in run.rows if r["embodiment"] == emb]
        train = [r for r in mine if r["part"] == TRAINING]
        moods = {mo: group_stats([r for r in train if r["mood"] == mo], ck, seed)
                 for mo in dict.fromkeys(r["mood"] for r in train)}
        scen = {p: group_stats([r for r in mine if r["part"] == p], ck, seed)
                for p in dict.fromkeys(r["part"] for r in mine) if p != TRAINING}
        # pooled over moods: episodes of different moods are distinct units
        pooled = [dict(r, episode=(r["mood"], r["episode"])) for r in train]
        obs = observers(run, emb, ck, seed, mood_window_s, discriminator_window_s) if with_observers and ck else None
        doc["embodiment"][emb] = {"moods": moods, "scenarios": scen, "all_moods": group_stats(pooled, ck, seed),
                                  "observers": obs, "targets": targets(moods, obs)}
    return doc
