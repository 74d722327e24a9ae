"""Benchmark: an embodiment against the walking targets, printed as a table.

    python benchmarks/embodiment_targets.py [--embodiment bdx] [--seeds 10] [--workers 2]

1. The check probe's tracking probes (seed 0): commanded vs measured, error in percent.
2. Real-time factor on one core: the biped alone (no rendering), stepping a 20 s walk.
3. The stress_turn probe (fastest turn while walking fastest, sudden reversals, gait.energy 0 and 1).
4. Falls over the 60 s random command sequence for seeds 0..N-1 (one process per core), with gait.energy
   as drawn or held at the values of --energy.
Targets (issue 3): forward speed within 20% for commands >= 0.2 m/s, yaw rate within 20%, head tracking
error < 0.1 rad, no fall in >= 9 of 10 random sequences, >= 10x real time.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import time


def _random_run(args: tuple[str, int, float | None]) -> tuple[int, float | None, bool, float | None, float]:
    name, seed, energy = args
    import embodiments
    from embodiments.check import Probe, probes, random_probe_name, run_probe, with_energy

    robot = embodiments.make(name)
    probe = next(p for p in probes(robot, seed) if p.name == random_probe_name(60.0))
    if energy is not None:
        probe = Probe(probe.name, with_energy(probe.segments, energy), measure=())
    r = run_probe(robot, probe, seed)
    return seed, energy, r.fell, r.fall_time, r.realtime_factor


def _stress_run(name: str) -> tuple[bool, float | None, float]:
    import embodiments
    from embodiments.check import probes, run_probe

    robot = embodiments.make(name)
    r = run_probe(robot, next(p for p in probes(robot) if p.name == "stress_turn"))
    return r.fell, r.fall_time, r.duration


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--embodiment", default="bdx")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--energy", default="drawn",
                    help="comma-separated gait.energy variants of the random sequences: 'drawn' (as the sequence "
                         "draws it) and/or numbers held in every walking segment, e.g. drawn,0,1")
    args = ap.parse_args()

    import embodiments
    from embodiments.check import run_check
    from interface import CommandFrame

    robot = embodiments.make(args.embodiment)
    names = ["forward_50", "forward_100", "forward_energetic", "backward", "strafe_left", "strafe_right",
             "turn_left", "turn_right",
             "head_yaw_sweep", "head_pitch_sweep"]
    report = run_check(robot, seed=0, only=names)
    print(f"## {args.embodiment}: tracking (seed 0)\n")
    print("| probe | quantity | commanded | measured | error | error % | fell |")
    print("|---|---|---|---|---|---|---|")
    for p in report["probes"]:
        for k, c in p["commanded"].items():
            if abs(c) < 1e-9:
                continue
            m, e = p["measured"][k], p["error"][k]
            print(f"| {p['name']} | {k} | {c:+.3f} | {m:+.3f} | {e:.3f} | {100 * e / abs(c):.1f} | {p['fell']} |")

    robot.reset(0)
    t = time.perf_counter()
    for _ in range(20 * 50):
        robot.apply(CommandFrame(0.0, {"walk.vx": 0.6, "walk.yaw_rate": 0.3, "head.yaw": 0.3}, "walk"))
        robot.step()
    wall = time.perf_counter() - t
    print(f"\n## speed\n\n| what | real-time factor |\n|---|---|\n| 20 s walk, one core, apply+step | {20 / wall:.1f}x |")

    fell, at, dur = _stress_run(args.embodiment)
    print(f"\n## stress_turn probe ({dur:.0f} s: fastest turn while walking fastest, reversals; "
          "gait.energy 0 and 1)\n")
    print(f"fell: {fell}" + ("" if at is None else f" at {at:.1f} s"))

    energies = [None if e.strip() == "drawn" else float(e) for e in args.energy.split(",") if e.strip()]
    jobs = [(args.embodiment, s, e) for e in energies for s in range(args.seeds)]
    t = time.perf_counter()
    with mp.Pool(args.workers) as pool:
        runs = pool.map(_random_run, jobs)
    print(f"\n## 60 s random command sequences ({args.workers} processes, {time.perf_counter() - t:.0f} s)\n")
    print("| seed | gait.energy | fell | at (s) | real-time factor |\n|---|---|---|---|---|")
    for seed, energy, fell, at, rt in runs:
        shown = "drawn" if energy is None else energy
        print(f"| {seed} | {shown} | {fell} | {'' if at is None else f'{at:.1f}'} | {rt:.1f}x |")
    falls = sum(1 for r in runs if r[2])
    print(f"\nno fall in {len(runs) - falls} of {len(runs)} sequences")


if __name__ == "__main__":
    main()
