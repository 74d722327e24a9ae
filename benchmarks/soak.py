"""Soak: an hour (by default) of simulated interaction on one robot, faster than real time, to show that
memory and latency stay flat.

    OMP_NUM_THREADS=1 python benchmarks/soak.py [--minutes 60] [--embodiment bdx] [--checkpoint DIR]

The closed loop, in one process on one thread: a simulated participant (:mod:`autoop.hri.human`) moves in
the capture volume and leaves it now and then (untracked: the runtime gets None), and a fraction
``--dropout`` of the tracked mocap frames is lost (NaN); the model (default: the shipped checkpoint) drives
the robot through the streaming runtime (:mod:`autoop.runtime`) and the robot's adapter (clamping, safety
layer) in MuJoCo. Episodes of ``--episode-minutes`` are chained, each with the next participant and the next
mood, the robot, the person and the runtime reset; a fall ends its episode early (counted) and the next one
starts.

Every ``--block-minutes`` of simulated time prints one row: RSS at the end of the block (VmRSS of
/proc/self/status), the runtime's latency per 50 Hz tick (p50, p99, max of ``StreamingPredictor.step``,
planning ticks included), the model's latency per plan (p50, p99), physics ms per tick (``apply`` +
``step``), the real-time factor (simulated seconds / wall seconds of the block, everything included),
episodes started, falls, and the untracked and walking fractions.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

COLUMNS = ("block", "sim_min", "rss_mib", "tick_p50_ms", "tick_p99_ms", "tick_max_ms", "plan_p50_ms", "plan_p99_ms",
           "physics_ms", "rtf", "episodes", "falls", "untracked", "walk")
HEADER = ("| block | sim min | RSS MiB | tick p50 ms | tick p99 ms | tick max ms | plan p50 ms | plan p99 ms | "
          "physics ms/tick | real-time factor | episodes | falls | untracked | walk |")


def rss_mib() -> float:
    """Resident set size of this process (MiB), from /proc/self/status (Linux)."""
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmRSS line in /proc/self/status")


def soak(minutes: float = 60.0, embodiment: str = "bdx", model: Any = None, checkpoint: str | Path | None = None,
         block_minutes: float = 5.0, episode_minutes: float = 5.0, dropout: float = 0.01, seed: int = 0,
         on_block: Callable[[dict[str, Any]], None] | None = None,
         max_turn: float | None = None) -> list[dict[str, Any]]:
    """Run the soak (see the module docstring); returns one dict per block (keys: :data:`COLUMNS`).
    ``max_turn``: a diagnostic of the robot's envelope, ``|walk.yaw_rate|`` of every command clamped to it
    (normalized units) before the adapter."""
    import embodiments
    from autoop.hri.human import SimulatedHuman, sample_participants
    from autoop.model import default_checkpoint, load_checkpoint
    from autoop.runtime import RuntimeConfig, StreamingPredictor
    from interface import MOODS, CommandFrame, channel_index, quat_from_yaw
    from interface.timing import DT

    yaw_rate = channel_index("walk.yaw_rate")

    if model is None:
        model = load_checkpoint(checkpoint if checkpoint is not None else default_checkpoint())[0]
    total = int(round(minutes * 60.0 / DT))
    per_block = max(1, int(round(block_minutes * 60.0 / DT)))
    per_episode = max(1, int(round(episode_minutes * 60.0 / DT)))
    robot = embodiments.make(embodiment)
    volume = robot.scene_config.capture_volume
    people = sample_participants(6, seed)
    noise = np.random.default_rng([seed, 1])
    lost = np.full(7, np.nan)
    rows: list[dict[str, Any]] = []
    episode = -1
    k_ep = per_episode  # start an episode on the first tick
    rt = obs = human = head = None
    block_tick, block_physics, block_plan = [], 0.0, []
    block_episodes = block_falls = block_untracked = block_walk = 0
    plans_read = 0
    wall0 = time.perf_counter()
    try:
        for k in range(total):
            if k_ep >= per_episode or obs.fallen:
                if rt is not None:
                    block_plan.extend(rt.stats.plan_ms[plans_read:])
                episode += 1
                rng = np.random.default_rng([seed, 2, episode])
                mood = MOODS[episode % len(MOODS)]
                rt = StreamingPredictor(model, mood, RuntimeConfig(seed=seed + episode))
                plans_read = 0
                yaw = float(rng.uniform(-np.pi, np.pi))
                obs = robot.reset(seed + episode, root_pose=np.concatenate([[0.0, 0.0, 0.0], quat_from_yaw(yaw)]))
                human = SimulatedHuman(people[episode % len(people)], volume, rng)
                head = human.reset()
                robot.set_human(head)
                k_ep = 0
                block_episodes += 1
            tracked = volume.contains(head[:2])
            seen = head if tracked else None
            if tracked and noise.random() < dropout:
                seen, tracked = lost, False
            t0 = time.perf_counter()
            frame = rt.step(k_ep * DT, obs.root_pose, seen)
            t1 = time.perf_counter()
            if max_turn is not None and abs(frame.axes[yaw_rate]) > max_turn:
                axes = frame.axes.copy()
                axes[yaw_rate] = np.clip(axes[yaw_rate], -max_turn, max_turn)
                frame = CommandFrame(frame.t, axes, frame.mode, frame.behavior)
            applied = robot.apply(frame)
            obs = robot.step()
            t2 = time.perf_counter()
            head = human.step(DT, obs.root_pose)
            robot.set_human(head)
            k_ep += 1
            block_tick.append(t1 - t0)
            block_physics += t2 - t1
            block_untracked += not tracked
            block_walk += applied.frame.mode == "walk"
            if len(rt.stats.plan_ms) > plans_read:
                block_plan.extend(rt.stats.plan_ms[plans_read:])
                plans_read = len(rt.stats.plan_ms)
            if obs.fallen:
                block_falls += 1
            if (k + 1) % per_block == 0 or k + 1 == total:
                wall = time.perf_counter()
                n = len(block_tick)
                ticks_ms = 1e3 * np.asarray(block_tick)
                plans = np.asarray(block_plan) if block_plan else np.full(1, np.nan)
                row = {
                    "block": len(rows) + 1, "sim_min": (k + 1) * DT / 60.0, "rss_mib": rss_mib(),
                    "tick_p50_ms": float(np.percentile(ticks_ms, 50)), "tick_p99_ms": float(np.percentile(ticks_ms, 99)),
                    "tick_max_ms": float(ticks_ms.max()), "plan_p50_ms": float(np.percentile(plans, 50)),
                    "plan_p99_ms": float(np.percentile(plans, 99)), "physics_ms": 1e3 * block_physics / n,
                    "rtf": n * DT / (wall - wall0), "episodes": block_episodes, "falls": block_falls,
                    "untracked": block_untracked / n, "walk": block_walk / n,
                }
                rows.append(row)
                if on_block is not None:
                    on_block(row)
                wall0 = wall
                block_tick, block_physics, block_plan = [], 0.0, []
                block_episodes = block_falls = block_untracked = block_walk = 0
    finally:
        robot.close()
    return rows


def format_row(r: dict[str, Any]) -> str:
    return (f"| {r['block']} | {r['sim_min']:.1f} | {r['rss_mib']:.1f} | {r['tick_p50_ms']:.3f} | "
            f"{r['tick_p99_ms']:.2f} | {r['tick_max_ms']:.1f} | {r['plan_p50_ms']:.2f} | {r['plan_p99_ms']:.2f} | "
            f"{r['physics_ms']:.3f} | {r['rtf']:.1f}x | {r['episodes']} | {r['falls']} | {r['untracked']:.2f} | "
            f"{r['walk']:.2f} |")


def summary(rows: list[dict[str, Any]]) -> str:
    """Drift from the first block to the last: RSS and tick p99."""
    first, last = rows[0], rows[-1]
    rss = [r["rss_mib"] for r in rows]
    return (f"RSS {first['rss_mib']:.1f} MiB after block 1, {last['rss_mib']:.1f} MiB after block {last['block']} "
            f"({last['rss_mib'] - first['rss_mib']:+.1f} MiB; range {min(rss):.1f}-{max(rss):.1f}); tick p99 "
            f"{first['tick_p99_ms']:.2f} -> {last['tick_p99_ms']:.2f} ms; plan p99 {first['plan_p99_ms']:.2f} -> "
            f"{last['plan_p99_ms']:.2f} ms; falls {sum(r['falls'] for r in rows)}; episodes "
            f"{sum(r['episodes'] for r in rows)}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=60.0, help="simulated minutes (default 60)")
    ap.add_argument("--embodiment", default="bdx", help="robot name (default bdx)")
    ap.add_argument("--checkpoint", type=Path, default=None, help="run directory (default: the shipped one)")
    ap.add_argument("--block-minutes", type=float, default=5.0, help="simulated minutes per row (default 5)")
    ap.add_argument("--episode-minutes", type=float, default=5.0, help="simulated minutes per episode (default 5)")
    ap.add_argument("--dropout", type=float, default=0.01, help="fraction of tracked mocap frames lost as NaN")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None, help="also write the rows to this JSON file")
    ap.add_argument("--max-turn", type=float, default=None,
                    help="diagnostic: clamp |walk.yaw_rate| of every command to this (normalized) before the adapter")
    args = ap.parse_args(argv)
    if not args.minutes > 0 or not args.block_minutes > 0 or not args.episode_minutes > 0:
        ap.error("--minutes, --block-minutes and --episode-minutes must be positive")
    if args.max_turn is not None and not 0 < args.max_turn <= 1:
        ap.error("--max-turn must lie in (0, 1]")

    import torch

    torch.set_num_threads(1)
    print(f"## soak: {args.minutes:g} simulated minutes on {args.embodiment}, one thread, "
          f"{args.episode_minutes:g}-minute episodes, dropout {args.dropout:g}\n")
    print(HEADER)
    print("|" + "---|" * len(COLUMNS))
    sys.stdout.flush()
    start = time.perf_counter()

    def show(row: dict[str, Any]) -> None:
        print(format_row(row), flush=True)

    rows = soak(args.minutes, args.embodiment, checkpoint=args.checkpoint, block_minutes=args.block_minutes,
                episode_minutes=args.episode_minutes, dropout=args.dropout, seed=args.seed, on_block=show,
                max_turn=args.max_turn)
    wall = time.perf_counter() - start
    print(f"\n{summary(rows)}; wall {wall:.0f} s ({args.minutes * 60.0 / wall:.1f}x real time overall)")
    if args.json is not None:
        args.json.write_text(json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows,
                                         "wall_s": wall}, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
