"""Benchmark: leg inverse kinematics, closed form (bdx) against mink's differential IK (the generic walker).

    python benchmarks/ik_speed.py [--repeats 2000]

Prints a table: bdx's closed-form 6-DoF leg solve per leg, and one walker tick's mink solve of both legs
onto their sole targets for each walker robot (one iteration, as the walker runs it).
"""

from __future__ import annotations

import argparse
import time

import numpy as np


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=2000)
    args = ap.parse_args()

    import embodiments
    from embodiments.bdx.model import SHANK, THIGH
    from embodiments.locomotion.frames import rot
    from embodiments.locomotion.leg_ik import solve_leg
    from embodiments.walker import WalkerController

    print("| solver | robot | per call |\n|---|---|---|")
    R = rot(0.1)
    hip, ankle = np.array([0.0, 0.05, 0.3]), np.array([0.03, 0.06, 0.04])
    t = time.perf_counter()
    for _ in range(10 * args.repeats):
        solve_leg(hip, R, ankle, R, THIGH, SHANK, 0.2)
    print(f"| closed form, one leg | bdx | {(time.perf_counter() - t) / (10 * args.repeats) * 1e6:.1f} us |")
    for name in embodiments.names():
        robot = embodiments.make(name)
        c = robot.controller
        if not isinstance(c, WalkerController):
            continue
        half = 0.5 * c.cfg.gait.spacing
        q = c._plan.copy()
        targets = [c._sole_transform(0.0, half, 0.0, 0.0), c._sole_transform(0.02, -half, 0.01, 0.05)]
        t = time.perf_counter()
        for _ in range(args.repeats):
            c.ik.solve(q, targets)
        print(f"| mink, both legs, {c.cfg.ik_iterations} iteration | {name} | "
              f"{(time.perf_counter() - t) / args.repeats * 1e3:.3f} ms |")


if __name__ == "__main__":
    main()
