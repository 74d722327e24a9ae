"""Benchmark: closed-loop evaluation speed per embodiment, model and physics time split.

    python benchmarks/eval_speed.py [--checkpoint autoop/checkpoints/default] [--data DIR] [--seconds 30]

One process, one thread (the evaluation runs one such process per core). For each registered embodiment
and each policy (the model through the runtime, the scripted operator), one rollout of a test episode's
human motion: the real-time factor, milliseconds per 50 Hz tick in the policy and in the physics, and the
model's plan latency. Target (issue 7): at least 10x real time per core on the biped.

Also measures whether batching model calls across episodes would pay on this CPU: the time of one plan at
batch 1 against the time per window at batch 8 and 32 (the evaluation batches only where that is faster).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", type=Path, default=Path("autoop/checkpoints/default"))
    ap.add_argument("--data", type=Path, default=None, help="dataset with test episodes (default: a made-up walk)")
    ap.add_argument("--seconds", type=float, default=30.0)
    args = ap.parse_args()

    import numpy as np
    import torch

    import embodiments
    from autoop.data.store import Dataset
    from autoop.eval.evaluate import select_episodes
    from autoop.eval.plots import static_human_episode
    from autoop.eval.rollout import ModelPolicy, ScriptedPolicy, rollout
    from autoop.model import load_checkpoint

    torch.set_num_threads(1)
    model = load_checkpoint(args.checkpoint)[0]
    if args.data is not None:
        ds = Dataset.open(args.data)
        episode = ds.episode(select_episodes(ds, "test", ["default"])[0])
    else:
        episode = static_human_episode("default", args.seconds, (2.5, 1.0))
    print(f"## closed loop, one thread, {args.seconds:.0f} s rollouts ({args.checkpoint})\n")
    print("| embodiment | policy | real-time factor | policy ms/tick | physics ms/tick | plan p50 ms | plan p99 ms |")
    print("|---|---|---|---|---|---|---|")
    for name in embodiments.names():
        try:
            robot = embodiments.make(name)
        except Exception as e:  # noqa: BLE001  (report a robot that cannot be built, go on)
            print(f"| {name} | - | not built: {e} | | | | |")
            continue
        for policy in (ModelPolicy(model), ScriptedPolicy()):
            r = rollout(robot, episode, policy, seed=0, seconds=args.seconds)
            ticks = len(r.axes)
            st = r.policy_stats
            p50 = f"{st['plan_ms_p50']:.2f}" if st else "-"
            p99 = f"{st['plan_ms_p99']:.2f}" if st else "-"
            print(f"| {name} | {policy.name} | {r.metrics()['real_time_factor']:.1f}x | "
                  f"{1e3 * r.policy_seconds / ticks:.3f} | {1e3 * r.physics_seconds / ticks:.3f} | {p50} | {p99} |")
        robot.close()

    print("\n## batching plans across episodes (one thread)\n")
    print("| batch | ms per call | ms per window |\n|---|---|---|")
    m = model.config.past_frames
    for b in (1, 8, 32):
        human = torch.randn(b, m, 8)
        human[..., 7] = 1.0
        past = torch.zeros(b, m, 11)
        mood = torch.zeros(b, dtype=torch.int64)
        gen = torch.Generator().manual_seed(0)
        for _ in range(3):
            model.predict(human, past, mood, generator=gen)
        times = []
        for _ in range(20 if b > 1 else 100):
            t = time.perf_counter()
            model.predict(human, past, mood, generator=gen)
            times.append(time.perf_counter() - t)
        ms = 1e3 * float(np.median(times))
        print(f"| {b} | {ms:.2f} | {ms / b:.2f} |")


if __name__ == "__main__":
    main()
