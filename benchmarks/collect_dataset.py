"""Benchmark: collect the paper-sized dataset (Table I: 37 minutes at 50 Hz) and print a table.

    python benchmarks/collect_dataset.py [--out DIR] [--workers 2] [--seed 0]

Target (issue 5): at most 10 minutes wall time on 2 cores. Prints the wall time, the real-time factor,
falls, and per-mood statistics that show the moods apart.
"""

from __future__ import annotations

import argparse
import shutil
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", type=Path, default=None, help="dataset directory (default: a temporary one)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--minutes", default="default=8,angry=6,sad=8,shy=7,happy=8")
    args = ap.parse_args()

    from autoop.data.plot import episodes_by_mood, mood_stats
    from autoop.data.store import Dataset
    from autoop.hri.collect import CollectConfig, collect, parse_minutes

    tmp = None
    out = args.out
    if out is None:
        tmp = Path(tempfile.mkdtemp(prefix="autoop-collect-"))
        out = tmp / "ds"
    cfg = CollectConfig(parse_minutes(args.minutes), seed=args.seed)
    t = time.perf_counter()
    report = collect(out, cfg, workers=args.workers)
    wall = time.perf_counter() - t
    ds = Dataset.open(out)
    sim = ds.total_frames / ds.fps
    print(f"## collection ({args.workers} workers, seed {args.seed})\n")
    print("| episodes | top-up episodes | simulated minutes | wall (s) | real-time factor | falls | still short |\n"
          "|---|---|---|---|---|---|---|")
    short = ", ".join(f"{m} {s:.0f} s" for m, s in report.short_seconds.items()) or "-"
    print(f"| {len(ds)} | {report.top_up_episodes} | {sim / 60:.1f} | {wall:.0f} | {sim / wall:.1f}x | "
          f"{len(report.falls)} | {short} |")
    stats = mood_stats(episodes_by_mood(ds))
    keys = ["episodes", "minutes", "mean_distance_m", "mean_facing_angle_deg", "mean_head_pitch", "mean_speed_m_s",
            "walk_fraction", "behaviors_per_minute"]
    print("\n## per mood\n")
    print("| mood | " + " | ".join(keys) + " |")
    print("|---" * (len(keys) + 1) + "|")
    for mood, s in stats.items():
        print(f"| {mood} | " + " | ".join(f"{s[k]:.2f}" if isinstance(s[k], float) else str(s[k]) for k in keys) + " |")
    if tmp is not None:
        shutil.rmtree(tmp)


if __name__ == "__main__":
    main()
