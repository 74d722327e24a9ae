"""Wall time of `autoop demo` at its default sizes, per stage, against its budget (5 minutes on 2 cores).

Runs the demo into a temporary folder (or ``--out``) with the shipped checkpoint and prints a table of the
stages' wall times from its ``demo.json``. Run it on an otherwise idle machine: the budget is for 2 cores.

    python benchmarks/demo_wall.py [--out DIR] [--budget 300]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import tempfile
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--out", default=None, help="demo output folder (new or empty; default: a temporary one)")
    ap.add_argument("--budget", type=float, default=300.0, help="seconds the whole demo may take (default 300)")
    args = ap.parse_args()

    from autoop.demo import DemoConfig, run_demo

    # a temporary folder only where no --out is given
    with contextlib.nullcontext(None) if args.out else tempfile.TemporaryDirectory() as tmp:
        out = Path(args.out) if args.out else Path(tmp) / "demo"
        run_demo(out, DemoConfig(), stream=io.StringIO())
        doc = json.loads((out / "demo.json").read_text())
    print("| stage | wall, s |")
    print("|---|---|")
    print(f"| setup | {doc['setup_seconds']:.1f} |")
    for name, seconds in doc["stage_seconds"].items():
        print(f"| {name} | {seconds:.1f} |")
    total = doc["total_seconds"]
    print(f"| **total** | {total:.1f} (budget {args.budget:.0f}: {'within' if total <= args.budget else 'OVER'}) |")


if __name__ == "__main__":
    main()
