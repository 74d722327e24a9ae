"""``autoop demo``: the main job end to end on embedded defaults (fresh data, zero-shot evaluation on every
robot, simulated studies, videos, one report). See :mod:`autoop.demo`."""

from __future__ import annotations

import argparse
import os
from dataclasses import replace

from autoop.cli import args as a


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "demo", help="the main job end to end: fresh data, zero-shot evaluation, studies, videos, one report",
        description="With the shipped checkpoint and nothing else prepared: collects a small held-out set of "
                    "simulated human motions, evaluates the model zero-shot on every registered robot against "
                    "the scripted operator, pilots the mood- and operator-recognition studies with scripted "
                    "observers, records a short video per robot, and writes OUT/report.md and OUT/report.html "
                    "(about 5 minutes on 2 cores; --quick: seconds, for trying it out).",
    )
    p.add_argument("--out", type=a.OutPath("dir"), default="autoop_demo", help="new or empty output directory")
    p.add_argument("--seed", type=a.SEED, default=None, help="seed of the fresh data and the study (default 1; "
                   "the training data used 0)")
    p.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), default=None,
                   help="trained run directory (default: the shipped checkpoint, autoop/checkpoints/default)")
    p.add_argument("--quick", action="store_true", help="tiny sizes: checks the pipeline, numbers mean little")
    p.add_argument("--workers", type=a.COUNT, default=None, help="processes for rollouts (default 2)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: the GL back end is chosen then
    from autoop.demo import DemoConfig, quick_config, run_demo

    cfg = quick_config() if args.quick else DemoConfig()
    changes = {k: v for k, v in {"seed": args.seed, "checkpoint": args.checkpoint, "workers": args.workers}.items()
               if v is not None}
    html = run_demo(args.out, replace(cfg, **changes))
    print(f"report: {html.with_name('report.md')}")
    print(f"report: {html}")
    return 0
