"""Benchmark: does a robot's controller survive the scripted operator? Replays the operator on every episode
of a fidelity set (its human motion, seed 0) and prints which episodes fell and when.

    python benchmarks/operator_falls.py --embodiment g1 [--set fidelity-v1] [--parts training,passes-close] [--workers 2]

The operator's command patterns (mode switches in mid-turn, behaviors while stepping) are harder on a
walking controller than the check probe's random sequences: this is the controller-side half of the
fidelity benchmark's fall column, without the model, about 4 minutes for the 70 episodes of fidelity-v1 on
2 cores. The set is built by ``autoop fidelity`` (or reused when present).
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time


def _run(args: tuple[str, str, str, int]) -> tuple[str, int, str, bool, float | None]:
    name, root, part, episode = args
    import embodiments
    from autoop.eval.fidelity_set import open_set
    from autoop.eval.rollout import ScriptedPolicy, rollout

    ep = open_set(root).parts[part].episode(episode)
    r = rollout(embodiments.make(name), ep, ScriptedPolicy(), 0)
    return part, episode, ep.meta.mood, r.fell, r.fall_time


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--embodiment", default="g1")
    ap.add_argument("--set", default="fidelity-v1", help="the fidelity set's folder")
    ap.add_argument("--parts", default="", help="comma-separated parts (default: all)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    from autoop.eval.fidelity_set import open_set

    fset = open_set(args.set)
    parts = [p for p in args.parts.split(",") if p] or list(fset.parts)
    jobs = [(args.embodiment, str(fset.root), p, i) for p in parts for i in range(len(fset.parts[p]))]
    t = time.perf_counter()
    with mp.Pool(args.workers) as pool:
        runs = pool.map(_run, jobs)
    print(f"## {args.embodiment}: the scripted operator on {fset.spec.version} ({len(runs)} episodes, "
          f"{time.perf_counter() - t:.0f} s)\n")
    print("| part | episode | mood | fell at (s) |\n|---|---|---|---|")
    for part, i, mood, fell, at in runs:
        if fell:
            print(f"| {part} | {i} | {mood} | {at:.1f} |")
    falls = sum(r[3] for r in runs)
    print(f"\nfalls: {falls} of {len(runs)} episodes")


if __name__ == "__main__":
    main()
