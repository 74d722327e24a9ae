"""``autoop play``: be the participant. Walk the person around a robot that the model (or the scripted
operator) drives, switch mood, robot and policy live, and watch it in MuJoCo's viewer or a browser
(docs/play.md)."""

from __future__ import annotations

import argparse

from autoop.cli import args as a
from autoop.cli.output import print_json
from autoop.cli.teleop_cmd import DEVICE, FRAME_SECONDS, SPLIT, _layouts

POLICY = a.Name(("model", "scripted"), kind="policy")
VIEWER = a.Name(("browser", "mujoco", "none"), kind="viewer")  # autoop.teleop.viewers.VIEWERS


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "play", help="be the participant: walk around a robot that the model drives, and watch it",
        description="Be the participant: walk the person around a simulated robot with the keyboard, a gamepad or "
                    "a script (left stick walks, right stick x turns) while the trained model (--policy model) or "
                    "the scripted expert operator (--policy scripted) drives the robot. Switch mood, robot and "
                    "policy live from the browser view's controls or the device's buttons (Y mood, X policy, B "
                    "robot, start pause). --viewer browser serves the scene, the status and the controls on "
                    "127.0.0.1:PORT (open it through an SSH tunnel); --viewer mujoco opens MuJoCo's viewer where a "
                    "display exists. --out records every frame as autoop teleop does. docs/play.md.",
    )
    p.add_argument("--embodiment", type=a.embodiment(), default="bdx", help="robot to start with (default bdx)")
    p.add_argument("--mood", type=a.mood(), default="default", help="mood the robot expresses first (default default)")
    p.add_argument("--policy", type=POLICY, default="model",
                   help="who drives the robot first: model (--checkpoint) or scripted (the scripted operator)")
    p.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), default=None,
                   help="the trained model (default: the shipped autoop/checkpoints/default)")
    p.add_argument("--person-device", type=DEVICE, default="keyboard",
                   help="what walks the person: keyboard (pygame window), gamepad (pygame joystick) or scripted "
                        "(--script)")
    p.add_argument("--script", type=a.InPath("file", "input script"), default=None,
                   help="JSON event stream for --person-device scripted (docs/teleop.md, 'Scripts')")
    p.add_argument("--pad-layout", type=a.Name(_layouts, kind="pad layout"), default="xbox",
                   help="button/axis numbering of the gamepad (default xbox)")
    p.add_argument("--pad-index", type=a.NON_NEGATIVE_COUNT, default=0, help="which joystick (default 0)")
    p.add_argument("--viewer", type=VIEWER, default="browser",
                   help="browser (a web page on 127.0.0.1:--port), mujoco (MuJoCo's viewer, needs a display) or none")
    p.add_argument("--port", type=a.PORT, default=8080, help="port of the browser view on 127.0.0.1 (default 8080)")
    p.add_argument("--seconds", type=a.SECONDS, default=None,
                   help="session length on the loop's clock, s (default: the script's length, or until Ctrl-C or "
                        "the page's quit)")
    p.add_argument("--out", type=a.OutPath("dir"), default=None,
                   help="record the session into this dataset (created or appended to; default: not recorded)")
    p.add_argument("--episode-seconds", type=a.at_least(FRAME_SECONDS), default=60.0,
                   help="length of one recorded episode, s (default 60); a change of mood, policy or robot starts "
                        "a new one")
    p.add_argument("--participant", default="live", help="participant id recorded with the episodes")
    p.add_argument("--split", type=SPLIT, default="train", help="split of the recorded episodes (default train)")
    p.add_argument("--seed", type=a.SEED, default=0, help="seeds the robot, the scripted operator and the model")
    p.add_argument("--realtime", action=argparse.BooleanOptionalAction, default=True,
                   help="pace the loop at 50 Hz on the wall clock (default on)")
    p.add_argument("--deadman", action=argparse.BooleanOptionalAction, default=False,
                   help="commands reach the robot only while the person device holds the dead-man (left trigger; "
                        "space on the keyboard); default off")
    p.add_argument("--threads", type=a.COUNT, default=1, help="CPU threads for torch (default 1)")
    p.add_argument("--json", action="store_true", help="print the session report as JSON")
    p.set_defaults(func=run_play_cmd)


def run_play_cmd(args: argparse.Namespace) -> int:
    from autoop.teleop.play_setup import build_play
    from autoop.teleop.viewers import viewing

    setup = build_play(args)
    with viewing(args.viewer, controls=setup.controls, port=args.port) as observers:
        report = setup.run(observers=observers)
    if args.json:
        print_json(report.to_dict())
    else:
        tm = report.timing()
        print(f"play: {report.frames} frames" + (f" recorded into {report.dataset} (session {report.session}, "
                                                   f"episodes {report.episodes})" if report.dataset else "")
              + f"; tick p50 {tm['p50_ms']:.1f} ms, p99 {tm['p99_ms']:.1f} ms, {report.late_ticks} late tick(s)"
              + ("; interrupted" if report.interrupted else ""))
    return 130 if report.interrupted else 0
