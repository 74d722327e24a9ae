"""Benchmark: the check's push probe on an embodiment, printed as a markdown table.

    python benchmarks/push_probe.py [--embodiment bdx] [--steps 6] [--max 1.0] [--seed 0] [--workers 2]

The largest 0.2 s horizontal push (constant force on the root body's centre of mass) the robot survives in 8
directions of its heading frame (0 deg = forward, 90 deg = left), standing and walking at 50% of the vx
range, each found by a bisection over the force between 0 and ``--max`` x body weight; every trial starts
from a fresh reset with seed ``--seed`` (see ``embodiments/check.py``). The (condition, direction) bisections
run in ``--workers`` processes; the numbers are the same as ``autoop embodiment check NAME --probe push``.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time

_ROBOT = None


def _threshold(args: tuple[str, dict, str, float]):
    """One (condition, direction) bisection in a worker, on that worker's own robot."""
    global _ROBOT  # noqa: PLW0603 - one robot per worker process, built on its first job
    name, opts, condition, direction = args
    import embodiments
    from embodiments.check import push_threshold

    if _ROBOT is None:
        _ROBOT = embodiments.make(name)
    return push_threshold(_ROBOT, condition, direction, **opts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--embodiment", default="bdx")
    ap.add_argument("--steps", type=int, default=6, help="bisection steps per direction")
    ap.add_argument("--max", type=float, default=1.0, help="upper end of the bisection, fraction of body weight")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()

    import embodiments
    from embodiments.check import run_push_probe

    robot = embodiments.make(args.embodiment)
    opts = {"seed": args.seed, "max_fraction": args.max, "steps": args.steps}
    t = time.perf_counter()
    if args.workers > 1:
        with mp.Pool(args.workers) as pool:
            report = run_push_probe(robot, **opts, map_jobs=lambda jobs: pool.map(
                _threshold, [(args.embodiment, opts, c, d) for c, d in jobs], chunksize=1))
    else:
        report = run_push_probe(robot, **opts)
    wall = time.perf_counter() - t
    w, dur = report["body_weight_n"], report["duration_s"]
    print(f"## {args.embodiment}: largest {dur:.2f} s push survived (seed {args.seed})\n")
    print(f"Body weight {w:.1f} N; bisection over 0..{args.max:g} x weight in {args.steps} steps (resolution "
          f"{args.max / 2 ** args.steps:.3f} x weight); {report['trials']} trials, {report['sim_seconds']:.0f} s "
          f"simulated in {wall:.0f} s ({args.workers} processes).\n")
    print("| direction (deg) | standing N | standing x weight | standing N s | walking N | walking x weight "
          "| walking N s |")
    print("|---|---|---|---|---|---|---|")
    st, wk = report["standing"], report["walking"]
    for i, d in enumerate(st["directions_deg"]):
        cells = []
        for s in (st, wk):
            at_least = ">= " if s["saturated"][i] else ""
            cells += [f"{at_least}{s['force_n'][i]:.1f}", f"{at_least}{s['fraction_of_weight'][i]:.3f}",
                      f"{at_least}{s['impulse_ns'][i]:.2f}"]
        print(f"| {d:g} | {' | '.join(cells)} |")
    cells = []
    for s in (st, wk):
        f = s["min_fraction"]
        cells += [f"{f * w:.1f}", f"{f:.3f} ({s['min_direction_deg']:g} deg)", f"{f * w * dur:.2f}"]
    print(f"| **min** | {' | '.join(cells)} |")
    if any(st["saturated"] + wk["saturated"]):
        print("\n>= : survived every push tried (raise --max to find the threshold)")
    for name, s in (("standing", st), ("walking", wk)):
        if s["fell_unpushed"]:
            print(f"\n{name}: fell without any push (every direction reads 0)")


if __name__ == "__main__":
    main()
