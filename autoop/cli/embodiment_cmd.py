"""``autoop embodiment``: list robots and run the check probe on one."""

from __future__ import annotations

import argparse
import os
from typing import Any

from autoop.cli import args as a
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
        # A description is printed as written (only help strings are %-formatted): one "%", not "%%".
        description="Stand; walk forward at 50% and 100% of the vx range; backward; strafe and turn both ways; "
                    "head yaw and pitch sweeps; every supported behavior; walk/stand switches; a random command "
                    "sequence of --random-seconds (probe random_60s by default, named after its length; `--probe "
                    "random` selects it at any length); the push probe (the largest 0.2 s horizontal push survived "
                    "in 8 directions, standing and walking at 50% of the vx range). Prints commanded vs measured "
                    "(physical units), "
                    "falls, assist, real-time factor, and the push table.",
    )
    check.add_argument("name", type=a.embodiment(), help="embodiment name (see `autoop embodiment list`)")
    check.add_argument("--json", action="store_true", help="print one JSON object")
    check.add_argument("--seed", type=a.SEED, default=0, help="seed of resets and of the random sequence")
    check.add_argument("--video", type=a.OutPath("file"), help="write an MP4 of every probe (offscreen MuJoCo rendering)")
    check.add_argument("--probe", action="append", help="run only this probe (repeatable; `push`: the push probe; `random`: the random sequence)")
    check.add_argument("--skip", action="append", metavar="PROBE", help="leave this probe out (repeatable)")
    check.add_argument("--random-seconds", type=a.SECONDS, default=60.0, help="length of the random sequence, s (the probe is named after it: random_20s)")
    check.add_argument("--push-max", type=a.Number(float, 0.0, 100.0, low_open=True), default=1.0,
                       help="push probe: the bisection's upper end, a fraction of body weight")
    check.add_argument("--push-steps", type=a.Number(int, 1, 30), default=6,
                       help="push probe: bisection steps per direction (resolution push-max / 2**steps)")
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
                           on_frame=on_frame, skip=args.skip,
                           push_options={"max_fraction": args.push_max, "steps": args.push_steps},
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
    if rows:
        print(table(["probe", "commanded", "measured", "error", "fell", "assist", "speed"], rows))
    if "push" in report:
        if rows:
            print()
        print_push(report["push"])
    if report["unsupported"]:
        print("\nnot supported: " + "; ".join(report["unsupported"]))
    if report.get("video"):
        print(f"\nvideo: {report['video']}")


def print_push(push: dict[str, Any]) -> None:
    """The push probe's table: the largest push survived per direction, standing and walking."""
    if "unsupported" in push:
        print(f"push: not run ({push['unsupported']})")
        return
    conditions = [c for c in ("standing", "walking") if c in push]
    print(f"push: largest {push['duration_s']:.2f} s horizontal push survived (body weight "
          f"{push['body_weight_n']:.1f} N; bisection over 0..{push['max_fraction']:g} x weight, "
          f"{push['bisection_steps']} steps; 0 deg = forward, 90 = left)")
    headers = ["direction"]
    for c in conditions:
        headers += [f"{c} N", f"{c} x weight", f"{c} N s"]
    rows = []
    for i, d in enumerate(push[conditions[0]]["directions_deg"]):
        row = [f"{d:g} deg"]
        for c in conditions:
            s = push[c]
            at_least = ">= " if s["saturated"][i] else ""
            row += [f"{at_least}{s['force_n'][i]:.1f}", f"{at_least}{s['fraction_of_weight'][i]:.3f}",
                    f"{at_least}{s['impulse_ns'][i]:.2f}"]
        rows.append(row)
    row = ["min"]
    for c in conditions:
        s = push[c]
        f = s["min_fraction"]
        row += [f"{f * push['body_weight_n']:.1f}", f"{f:.3f} ({s['min_direction_deg']:g} deg)",
                f"{f * push['body_weight_n'] * push['duration_s']:.2f}"]
    rows.append(row)
    print(table(headers, rows))
    if any(any(push[c]["saturated"]) for c in conditions):
        print(">= : survived every push tried (raise --push-max to find the threshold)")
    for c in conditions:
        if push[c]["fell_unpushed"]:
            print(f"{c}: fell without any push")
