"""Recipes over their training seeds, from one ``autoop fidelity`` result per seed, and two recipes paired.

Each result holds one checkpoint (one training seed), or several run together (each read as its own
result: :func:`autoop.eval.fidelity_results.load_results`), run on the same set against the same cached operator
rollouts (refused otherwise: different ``set_hash``, operators or operator rows). Per recipe and mood
(the set's training part), for FAE, TE, MSD, walk fraction, switches and behaviors per minute:

- the model - operator difference of the recipe (each episode: the mean over its seeds' checkpoints) with
  a 95 % bootstrap interval over episodes (:func:`autoop.eval.fidelity_stats.group_stats`);
- the difference of each training seed, their mean and a t-interval over the seeds (n = 3 gives a wide
  one: that is the point), and the worst seed (farthest from the operator);
- the observers of each seed's result (mood recognition, operator discriminator), mean and worst.

With ``--b``: recipe B - recipe A per mood, paired on the episodes (bootstrap over episodes), and the
same difference per training seed (seed i of B against seed i of A, as listed).

    python benchmarks/fidelity_seeds.py --a fidT_s0 fidT_s1 fidT_s2 --b fidO_s0 fidO_s1 fidO_s2 \\
        --names transformer ours [--embodiment bdx] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from autoop.eval.evaluate import SCRIPTED
from autoop.eval.fidelity_results import FidelityResultError, load_results, merge_results, observer_scores
from autoop.eval.fidelity_stats import group_stats, mean_abs_gap_over_moods, per_episode
from autoop.eval.fidelity_table import seed_t_interval, t_interval_text
from studies.stats import mean_ci

METRICS = ("fae_deg", "te_m", "msd", "walk_fraction", "mode_switches_per_min", "behaviors_per_min")
ALL = "all moods"


def recipe(rows: list[dict], checkpoints: list[str], docs: list[dict], emb: str) -> dict[str, Any]:
    """Per mood (and all moods): group_stats of the recipe, the per-seed differences and their t-interval."""
    moods = list(dict.fromkeys(r["mood"] for r in rows if r["policy"] == SCRIPTED))
    out: dict[str, Any] = {}
    for mood in [*moods, ALL]:
        sub = [r for r in rows if mood == ALL or r["mood"] == mood]  # episode ids are unique in the part
        g = group_stats(sub, checkpoints)
        m_out = {}
        for m in METRICS:
            e = g["metrics"][m]
            per_seed = [p["diff"] for p in e["per_checkpoint"]]
            m_out[m] = {"operator": e["operator"], "model": e["model"], "diff": e["diff"], "diff_ci": e["diff_ci"],
                        "per_seed": per_seed, "seed_t_interval": list(seed_t_interval(per_seed)),
                        "worst_seed": max(per_seed, key=abs)}
        out[mood] = m_out
    out["observers"] = [observer_scores(doc, emb) for doc in docs]
    # one number a seed: the mean over the moods of |model - operator|
    out["mean_abs_gap_over_moods"] = {m: [mean_abs_gap_over_moods(rows, c, m) for c in checkpoints] for m in METRICS}
    return out


def paired(rows_a: list[dict], cks_a: list[str], rows_b: list[dict], cks_b: list[str]) -> dict[str, Any]:
    """B - A per mood: over episodes (each recipe's mean over its seeds), and per training-seed pair."""
    mood_of = {r["episode"]: r["mood"] for r in rows_a if r["policy"] == SCRIPTED}  # ids unique in the part
    moods = list(dict.fromkeys(mood_of.values()))
    out: dict[str, Any] = {}
    for m in METRICS:
        a, b = per_episode(rows_a, cks_a, m), per_episode(rows_b, cks_b, m)
        seeds = [(per_episode(rows_a, ca, m), per_episode(rows_b, cb, m))
                 for ca, cb in zip(cks_a, cks_b, strict=False)]
        for mood in [*moods, ALL]:
            keys = sorted(k for k in set(a) & set(b) if mood == ALL or mood_of[k] == mood)
            d = [b[k] - a[k] for k in keys]
            per_seed = [float(np.mean([sb[k] - sa[k] for k in keys])) for sa, sb in seeds]
            out.setdefault(mood, {})[m] = {"diff": float(np.mean(d)), "diff_ci": list(mean_ci(d)),
                                           "per_seed": per_seed, "seed_t_interval": list(seed_t_interval(per_seed))}
    return out


def _cell(e: dict, d: int) -> str:
    lo, hi = e["diff_ci"]
    seeds = "/".join(f"{v:+.{d}f}" for v in e["per_seed"])
    return f"{e['diff']:+.{d}f} [{lo:+.{d}f}, {hi:+.{d}f}] ({seeds})"


DIGITS = {"fae_deg": 1, "te_m": 2, "msd": 2, "walk_fraction": 2, "mode_switches_per_min": 1, "behaviors_per_min": 1}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--a", type=Path, nargs="+", required=True, help="recipe A: one fidelity result per seed")
    ap.add_argument("--b", type=Path, nargs="+", default=None, help="recipe B, its seeds in A's order")
    ap.add_argument("--names", nargs=2, default=("A", "B"))
    ap.add_argument("--embodiment", default="bdx")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    try:
        loaded_a = [piece for f in args.a for piece in load_results(f)]
        loaded_b = [piece for f in args.b or () for piece in load_results(f)]
        rows, cks = merge_results(loaded_a + loaded_b, args.embodiment)  # one operator reference for both
    except FidelityResultError as e:
        raise SystemExit(str(e)) from None
    cks_a, cks_b = cks[:len(loaded_a)], cks[len(loaded_a):]
    rows_a = [r for r in rows if r["policy"] not in cks_b]
    rows_b = [r for r in rows if r["policy"] not in cks_a]
    recipes = {args.names[0]: recipe(rows_a, cks_a, [d for d, _ in loaded_a], args.embodiment)}
    doc: dict[str, Any] = {"embodiment": args.embodiment, "a": [str(f) for f in args.a], "recipes": recipes}
    if args.b:
        recipes[args.names[1]] = recipe(rows_b, cks_b, [d for d, _ in loaded_b], args.embodiment)
        doc["b"] = [str(f) for f in args.b]
        doc["b_minus_a"] = paired(rows_a, cks_a, rows_b, cks_b)
    print(f"{args.embodiment}: model - operator, mean over training seeds [95 % CI over episodes] "
          "(each seed's difference)\n")
    print("| recipe | mood | " + " | ".join(METRICS) + " |")
    print("|---|---|" + "---|" * len(METRICS))
    for name, r in recipes.items():
        for mood, ms in r.items():
            if mood not in ("observers", "mean_abs_gap_over_moods"):
                print(f"| {name} | {mood} | " + " | ".join(_cell(ms[m], DIGITS[m]) for m in METRICS) + " |")
    print()
    for name, r in recipes.items():
        obs = r["observers"]
        mr = [o["mood_recognition"] for o in obs]
        dc = [o["discriminator"] for o in obs]
        print(f"{name}: mood recognition {'/'.join(f'{v:.1%}' for v in mr)} (operator "
              f"{obs[0]['operator_mood_recognition']:.1%}); discriminator {'/'.join(f'{v:.1%}' for v in dc)} "
              f"(mean {np.mean(dc):.1%}, worst {max(dc):.1%})")
        for key, what in (("motion_discriminator", "the motion alone"),
                          ("body_discriminator", "the motion and the executed posture")):
            v = [o.get(key) for o in obs]
            if all(x is not None for x in v):
                print(f"  discriminator on {what}: {'/'.join(f'{x:.1%}' for x in v)} (mean {np.mean(v):.1%}, "
                      f"worst {max(v):.1%})")
        gaps = r["mean_abs_gap_over_moods"]
        print("  mean over moods of |model - operator|, each seed: " + "; ".join(
            f"{m} {'/'.join(f'{v:.{DIGITS[m]}f}' for v in gaps[m])}" for m in METRICS))
    if args.b:
        pairs = min(len(cks_a), len(cks_b))
        print(f"\n{args.names[1]} - {args.names[0]}, paired on the episodes [95 % CI] (each seed pair's difference: "
              f"{pairs} pair(s), the first {pairs} seeds of each as listed; t-interval over seed pairs, from two on)\n")
        print("| mood | " + " | ".join(METRICS) + " |")
        print("|---|" + "---|" * len(METRICS))
        for mood, ms in doc["b_minus_a"].items():
            cells = []
            for m in METRICS:
                cells.append(_cell(ms[m], DIGITS[m]) + t_interval_text(ms[m]["seed_t_interval"], DIGITS[m]))
            print(f"| {mood} | " + " | ".join(cells) + " |")
    if args.json:
        args.json.write_text(json.dumps(doc, indent=1))


if __name__ == "__main__":
    main()
