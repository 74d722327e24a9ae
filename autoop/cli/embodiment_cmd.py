"""``autoop embodiment``: list robots and run the check probe on one."""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

from autoop.cli.output import print_json, progress, table
from autoop.video import video_writer


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("embodiment", help="list robot adapters and probe them",
                       description="Robot adapters (embodiments) that share the operator interface.")
    esub = p.add_subparsers(dest="embodiment_command", metavar="SUBCOMMAND")
    esub.required = True

    ls = esub.add_parser("list", help="registered embodiments and what they do not support")
    ls.add_argument("--json", action="store_true", help="print one JSON object")
    ls.set_defaults(func=run_list)

    check = esub.add_parser(
        "check", help="run the fixed probe on an embodiment",
        description="Stand; walk forward at 50%% and 100%% of the vx range; backward; strafe and turn both ways; "
                    "head yaw and pitch sweeps; every supported behavior; walk/stand switches; a 60 s random "
                    "command sequence. Prints commanded vs measured (physical units), falls, assist, real-time factor.",
    )
    check.add_argument("name", help="embodiment name (see `autoop embodiment list`)")
    check.add_argument("--json", action="store_true", help="print one JSON object")
    check.add_argument("--seed", type=int, default=0, help="seed of resets and of the random sequence")
    check.add_argument("--video", type=Path, help="write an MP4 of every probe (offscreen MuJoCo rendering)")
    check.add_argument("--probe", action="append", help="run only this probe (repeatable)")
    check.add_argument("--random-seconds", type=float, default=60.0, help="length of the random sequence, s")
    check.set_defaults(func=run_check_cmd)


def run_list(args: argparse.Namespace) -> int:
    import embodiments

    rows = []
    for name in embodiments.names():
        cls = embodiments.get(name)
        caps = cls.capabilities(cls.__new__(cls))  # capabilities need no simulation
        rows.append({"name": name, "description": caps.description, "unsupported": caps.unsupported_report()})
    if args.json:
        print_json({"embodiments": rows})
    else:
        print(table(["name", "description", "unsupported"],
                    [[r["name"], r["description"], "; ".join(r["unsupported"]) or "-"] for r in rows]))
    return 0


def run_check_cmd(args: argparse.Namespace) -> int:
    os.environ.setdefault("MUJOCO_GL", "egl")
    import embodiments
    from embodiments.check import run_check

    robot = embodiments.make(args.name)
    writer = None
    on_frame = None
    if args.video:
        writer, on_frame = video_writer(args.video, robot)
    try:
        report = run_check(robot, seed=args.seed, only=args.probe, random_seconds=args.random_seconds,
                           on_frame=on_frame,
                           progress=lambda it: progress(it, f"probing {args.name}", quiet=args.json))
    finally:
        if writer is not None:
            writer.close()
        robot.close()
    if args.video:
        report["video"] = str(args.video)
    if args.json:
        print_json(report)
    else:
        _print_report(report)
    return 0


def _print_report(report: dict[str, Any]) -> None:
    rows = []
    for p in report["probes"]:
        cmd = ", ".join(f"{k} {v:+.3f}" for k, v in p["commanded"].items() if abs(v) > 1e-6) or "-"
        meas = ", ".join(f"{k} {p['measured'][k]:+.3f}" for k, v in p["commanded"].items() if abs(v) > 1e-6) or "-"
        err = ", ".join(f"{k} {p['error'][k]:.3f}" for k, v in p["commanded"].items() if abs(v) > 1e-6) or "-"
        rows.append([p["name"], cmd, meas, err, "FELL" if p["fell"] else "no", f"{p['assist_peak']:.2f}",
                     f"{p['realtime_factor']:.1f}x"])
    print(f"{report['embodiment']} (seed {report['seed']}): overall {report['realtime_factor']:.1f}x real time")
    print(table(["probe", "commanded", "measured", "error", "fell", "assist", "speed"], rows))
    if report["unsupported"]:
        print("\nnot supported: " + "; ".join(report["unsupported"]))
    if report.get("video"):
        print(f"\nvideo: {report['video']}")
