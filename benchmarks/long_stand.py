"""Benchmark: a long stand (squats, leaning, head motion, clips) and how far the feet move.

    python benchmarks/long_stand.py [--embodiment bdx] [--minutes 5] [--seeds 0,1,2]

Target (issue 15): 5 minutes of squats and clips move each foot less than 1 cm over the floor, no fall.
Prints one row per seed: the feet's ground-plane drift from start to end, the farthest either foot got,
the clips played, whether it fell, and the real-time factor.
"""

from __future__ import annotations

import argparse
import time


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--embodiment", default="bdx")
    ap.add_argument("--minutes", type=float, default=5.0)
    ap.add_argument("--seeds", default="0,1,2", help="comma-separated seeds")
    args = ap.parse_args(argv)

    import embodiments
    from embodiments.stand_drift import long_stand

    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    robot = embodiments.make(args.embodiment)
    print(f"## {args.embodiment}: long stand, {args.minutes:g} min per seed\n")
    print("| seed | fell | foot drift, start to end (mm) | farthest (mm) | clips | real-time factor |")
    print("|---|---|---|---|---|---|")
    for seed in seeds:
        t = time.perf_counter()
        r = long_stand(robot, args.minutes * 60.0, seed)
        wall = time.perf_counter() - t
        drift = " / ".join(f"{1000 * d:.1f}" for d in r.foot_drift_m)
        print(f"| {seed} | {r.fell} | {drift} | {1000 * r.max_foot_drift_m:.1f} | {len(r.clips)} | "
              f"{r.seconds / wall:.1f}x |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
