"""Paired comparison of two ``autoop fidelity`` results on the same set: checkpoint B - checkpoint A.

Reads each result's ``rollouts.jsonl``; per embodiment and mood, each episode's value is the model's mean
over evaluation seeds (and over the result's checkpoints), and the table gives the mean over episodes of
B - A with a 95 % bootstrap interval over episodes (studies.stats.mean_ci), for FAE, walk fraction and mode
switches per minute. Refuses results of different sets (``set_hash``).

    python benchmarks/fidelity_compare.py RESULT_A RESULT_B [--embodiment bdx] [--only-b RUN]

``--only-a`` / ``--only-b`` keep one checkpoint of a result of several (a recipe's training seeds): the
checkpoint as the result names it, or the end of that path (``--only-b sw5_s0``). ``--eval-seeds 1`` pairs
on evaluation seed 0 alone (a result of 2 seeds against one of 1).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

METRICS = ("fae_deg", "walk_fraction", "mode_switches_per_min", "behaviors_per_min")


def per_episode(folder: Path, only: str | None = None, seeds: set[int] | None = None) -> tuple[dict, str]:
    doc = json.loads((folder / "fidelity.json").read_text())
    models = set(doc["checkpoints"])
    if only is not None:
        models = {m for m in models if m == only or m.rstrip("/").endswith("/" + only.strip("/"))}
        if not models:
            raise SystemExit(f"{folder}: no checkpoint {only!r} among {', '.join(sorted(doc['checkpoints']))}")
    out: dict = {}
    for line in (folder / "rollouts.jsonl").read_text().splitlines():
        r = json.loads(line)
        if r["policy"] in models and r["part"] == "training" and (seeds is None or r["seed"] in seeds):
            out.setdefault((r["embodiment"], r["mood"], r["episode"]), []).append(r)
    return {k: {m: float(np.mean([r[m] for r in v])) for m in METRICS} for k, v in out.items()}, doc["set"]["set_hash"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("a", type=Path)
    ap.add_argument("b", type=Path)
    ap.add_argument("--embodiment", default=None)
    ap.add_argument("--only-a", default=None, help="one checkpoint of result A")
    ap.add_argument("--only-b", default=None, help="one checkpoint of result B")
    ap.add_argument("--eval-seeds", type=int, default=None,
                    help="use evaluation seeds 0..S-1 only (to pair a result of more seeds with one of fewer)")
    args = ap.parse_args()
    from studies.stats import mean_ci

    seeds = None if args.eval_seeds is None else set(range(args.eval_seeds))
    a, ha = per_episode(args.a, args.only_a, seeds)
    b, hb = per_episode(args.b, args.only_b, seeds)
    if ha != hb:
        raise SystemExit(f"different sets: {ha} against {hb}")
    keys = sorted(set(a) & set(b))
    print("| embodiment | mood | " + " | ".join(f"{m} B - A [95% CI]" for m in METRICS) + " |")
    print("|---|---|" + "---|" * len(METRICS))
    for emb in sorted({k[0] for k in keys}):
        if args.embodiment and emb != args.embodiment:
            continue
        for mood in dict.fromkeys(k[1] for k in keys if k[0] == emb):
            ks = [k for k in keys if k[:2] == (emb, mood)]
            cells = []
            for m in METRICS:
                d = [b[k][m] - a[k][m] for k in ks]
                lo, hi = mean_ci(d)
                cells.append(f"{np.mean(d):+.2f} [{lo:+.2f}, {hi:+.2f}]")
            print(f"| {emb} | {mood} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
