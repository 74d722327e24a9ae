"""Benchmark: closed-loop evaluation speed per embodiment, model and physics time split.

    python benchmarks/eval_speed.py [--checkpoint autoop/checkpoints/default] [--data DIR] [--seconds 30]

One process, one thread (the evaluation runs one such process per core). For each registered embodiment
and each policy (the model through the runtime, the scripted operator), one rollout of a test episode's
human motion: the real-time factor, milliseconds per 50 Hz tick in the policy and in the physics, and the
model's plan latency. Target (issue 7): at least 10x real time per core on the biped.

The model runs ``--side-by-side`` seeds (default 3) of the episode one by one, then as the evaluation runs
them by default: in one process with their plans batched (``autoop.eval.rollouts_batched``: each runs
alone until it needs a plan, then the plans are made together); each row is over its rollouts together.
The machine's speed drifts by 10-30 % within minutes, so compare rows of one run, and repeat. Then the model alone: one plan at batch 1 against the time per window
at batch 8 and 32.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path


def _row(robot: str, label: str, rs: list, p50: str, p99: str) -> None:
    """One table row: real-time factor and per-tick times over the rollouts ``rs`` together."""
    ticks = sum(len(r.axes) for r in rs)
    wall = sum(r.policy_seconds + r.physics_seconds for r in rs)
    print(f"| {robot} | {label} | {sum(r.seconds for r in rs) / wall:.1f}x | "
          f"{1e3 * sum(r.policy_seconds for r in rs) / ticks:.3f} | "
          f"{1e3 * sum(r.physics_seconds for r in rs) / ticks:.3f} | {p50} | {p99} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", type=Path, default=Path("autoop/checkpoints/default"))
    ap.add_argument("--data", type=Path, default=None, help="dataset with test episodes (default: a made-up walk)")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--side-by-side", type=int, default=3,
                    help="seeds run one by one and side by side, batched (1: skip the side-by-side row)")
    args = ap.parse_args()

    import numpy as np
    import torch

    import embodiments
    from autoop.data.store import Dataset
    from autoop.eval.evaluate import select_episodes
    from autoop.eval.plots import static_human_episode
    from autoop.eval.rollout import ModelPolicy, ScriptedPolicy, rollout, rollouts_batched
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
        k = max(args.side_by_side, 1)
        for label, policy, seeds in (("model", ModelPolicy(model), range(k)), ("scripted", ScriptedPolicy(), range(1))):
            rs = [rollout(robot, episode, policy, seed=s, seconds=args.seconds) for s in seeds]
            plans = [r.policy_stats for r in rs if r.policy_stats]
            p50 = f"{np.median([st['plan_ms_p50'] for st in plans]):.2f}" if plans else "-"
            p99 = f"{np.median([st['plan_ms_p99'] for st in plans]):.2f}" if plans else "-"
            shown = f"{label}, seeds 0-{len(rs) - 1} one by one" if len(rs) > 1 else label
            _row(name, shown, rs, p50, p99)
        robot.close()
        if args.side_by_side > 1:
            robots = [embodiments.make(name) for _ in range(k)]
            rs = rollouts_batched(robots, [episode] * k, [ModelPolicy(model) for _ in range(k)], list(range(k)),
                                  args.seconds)
            for rb in robots:
                rb.close()
            p50 = f"{np.median([r.policy_stats['plan_ms_p50'] for r in rs]):.2f} (batch of {k})"
            _row(name, f"model, seeds 0-{k - 1} side by side", rs, p50, "")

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
