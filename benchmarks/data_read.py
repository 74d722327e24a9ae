"""Benchmark: what the frame-data checksums (issue 21, item 4) cost when a dataset is read, and print a table.

    python benchmarks/data_read.py [--data DIR] [--repeats 3]

Without ``--data`` it writes a synthetic dataset the size of the paper's Table I (37 minutes at 50 Hz, in
one-minute episodes) to a temporary folder. Each row reads every episode's columns the way training does
(``Dataset.columns`` over the usable episodes), once with the checksums checked and once with them taken
out of the episode rows (as a dataset written before checksums reads), best of ``--repeats``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path


def _read(root: Path, strip: bool) -> float:
    from autoop.data.features import FEATURES
    from autoop.data.store import Dataset

    t0 = time.perf_counter()
    ds = Dataset.open(root)
    if strip:
        ds.episodes = [replace(e, checksums=None) for e in ds.episodes]
    ds.columns([f.name for f in FEATURES], episodes=ds.usable)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", type=Path, default=None, help="an existing dataset (default: a synthetic one)")
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = args.data
        if root is None:
            sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
            from autoop.data.store import DatasetWriter
            from factories import make_episode

            root = Path(tmp) / "ds"
            with DatasetWriter(root) as w:
                for k in range(37):
                    w.add(make_episode(k, n=3000, mood="default", start=60.0 * k))
        from autoop.data.store import Dataset

        ds = Dataset.open(root)
        frames = ds.total_frames
        plain = min(_read(root, strip=True) for _ in range(args.repeats))
        checked = min(_read(root, strip=False) for _ in range(args.repeats))
        print(f"{root}: {len(ds)} episodes, {frames} frames ({frames / ds.fps / 60:.1f} min)\n")
        print("| read | wall s | frames/s |")
        print("|---|---|---|")
        for name, t in (("columns, unchecked", plain), ("columns, checksums checked", checked)):
            print(f"| {name} | {t:.3f} | {frames / t:,.0f} |")
        print(f"\nchecksums add {checked - plain:.3f} s ({100 * (checked / plain - 1):.0f} %) to reading every frame")


if __name__ == "__main__":
    main()
