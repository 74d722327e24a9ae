"""``autoop teleop``: drive a simulated robot with a gamepad, the keyboard or a script, and record it
(docs/teleop.md)."""

from __future__ import annotations

import argparse

from autoop.cli import args as a
from autoop.cli.output import print_json
from autoop.data.episode import SPLITS

DEVICE = a.Name(("gamepad", "keyboard", "scripted"), kind="input device")
HUMAN = a.Name(("sim", "replay", "device"), kind="person source")
SPLIT = a.Name(SPLITS, kind="split")
DRIVER = a.Name(("model", "operator"), kind="driver")
VIEWER = a.Name(("auto", "browser", "mujoco", "none"), kind="viewer")  # autoop.teleop.viewers.VIEWERS + auto
#: One frame (s): the shortest episode.
FRAME_SECONDS = 0.02


def _layouts() -> tuple[str, ...]:
    return ("xbox", "playstation")  # autoop.teleop.pygame_devices.LAYOUTS (that module is not imported here)


def _scenarios() -> tuple[str, ...]:
    from autoop.hri.scenarios import SCENARIOS

    return tuple(SCENARIOS)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "teleop", help="drive a simulated robot with a gamepad and record the session",
        description="Be the operator: drive any registered robot in MuJoCo through the operator interface with a "
                    "gamepad, the keyboard or a scripted input stream, with a person around it (simulated, replayed "
                    "from a dataset, or driven by a second device). Hold the dead-man (left trigger; space on the "
                    "keyboard) or the robot stands. With --checkpoint the model drives and you take over with start "
                    "and hand back with back (shared autonomy). Every frame is recorded into OUT (appended: rerun to "
                    "record another session); Ctrl-C writes the episode in progress. docs/teleop.md.",
    )
    p.add_argument("--out", type=a.OutPath("dir"), required=True, help="dataset directory (created or appended to)")
    p.add_argument("--embodiment", type=a.embodiment(), default="bdx", help="robot to drive (default bdx)")
    p.add_argument("--mood", type=a.mood(), default="default", help="the mood you express (default default)")
    p.add_argument("--device", type=DEVICE, default="gamepad",
                   help="input device: gamepad (pygame joystick), keyboard (pygame window) or scripted (--script)")
    p.add_argument("--script", type=a.InPath("file", "input script"), default=None,
                   help="JSON event stream for --device scripted (docs/teleop.md, 'Scripts')")
    p.add_argument("--pad-layout", type=a.Name(_layouts, kind="pad layout"), default="xbox",
                   help="button/axis numbering of the gamepad (default xbox)")
    p.add_argument("--pad-index", type=a.NON_NEGATIVE_COUNT, default=0, help="which joystick (default 0)")
    p.add_argument("--human", type=HUMAN, default="sim",
                   help="the person: sim (a simulated participant), replay (--replay DATASET's head poses) or device "
                        "(walked live with --human-device)")
    p.add_argument("--scenario", type=a.Name(_scenarios, kind="scenario"), default="training",
                   help="kind of simulated person for --human sim (default training)")
    p.add_argument("--replay", type=a.InPath("dir", "dataset directory"), default=None,
                   help="dataset whose episode --replay-episode is replayed with --human replay")
    p.add_argument("--replay-episode", type=a.NON_NEGATIVE_COUNT, default=0, help="episode index to replay")
    p.add_argument("--human-device", type=DEVICE, default="scripted",
                   help="device walking the person with --human device (left stick walks, right stick x turns)")
    p.add_argument("--human-script", type=a.InPath("file", "input script"), default=None,
                   help="JSON event stream for --human-device scripted")
    p.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), default=None,
                   help="a trained model that drives; take over with start, hand back with back (shared autonomy)")
    p.add_argument("--start-driver", type=DRIVER, default="model",
                   help="who drives first with --checkpoint (default model)")
    p.add_argument("--operator", default="operator", help="operator id recorded with the episodes")
    p.add_argument("--participant", default=None, help="participant id (default: the simulated person's id)")
    p.add_argument("--seconds", type=a.SECONDS, default=None,
                   help="session length, s (default: the script's length, or until Ctrl-C)")
    p.add_argument("--episode-seconds", type=a.at_least(FRAME_SECONDS), default=60.0,
                   help="length of one recorded episode, s (default 60); each is committed when complete")
    p.add_argument("--seed", type=a.SEED, default=0, help="seeds the simulated person, the robot and the model")
    p.add_argument("--split", type=SPLIT, default="train", help="split of the recorded episodes (default train)")
    p.add_argument("--realtime", action=argparse.BooleanOptionalAction, default=None,
                   help="pace the loop at 50 Hz on the wall clock (default: on for a gamepad or keyboard, off for a "
                        "script)")
    p.add_argument("--record-input", type=a.OutPath("file"), default=None,
                   help="also save the device's input as a script that --device scripted replays")
    p.add_argument("--threads", type=a.COUNT, default=1, help="CPU threads for torch (default 1)")
    p.add_argument("--viewer", type=VIEWER, default="auto",
                   help="browser (a web page on 127.0.0.1:--port: the scene and the status), mujoco (MuJoCo's viewer, "
                        "needs a display), none, or auto (default): browser with a gamepad or the keyboard, none with "
                        "a script")
    p.add_argument("--port", type=a.PORT, default=8080, help="port of the browser view on 127.0.0.1 (default 8080)")
    p.add_argument("--json", action="store_true", help="print the session report as JSON")
    p.set_defaults(func=run_teleop)


def viewer_kind(viewer: str, device: str) -> str:
    """The viewer ``--viewer`` asks for; ``auto``: the browser view for a person at a gamepad or keyboard,
    none for a scripted stream."""
    if viewer != "auto":
        return viewer
    return "none" if device == "scripted" else "browser"


def run_teleop(args: argparse.Namespace) -> int:
    from autoop.teleop.cli_setup import build_session
    from autoop.teleop.viewers import viewing

    setup = build_session(args)
    with viewing(viewer_kind(args.viewer, args.device), port=args.port) as observers:
        report = setup.run(observers=observers)
    if args.json:
        print_json(report.to_dict())
    else:
        tm = report.timing()
        print(f"{report.dataset}: session {report.session}, {report.frames} frames in {len(report.episodes)} "
              f"episode(s) {report.episodes}; operator {report.operator_frames}, model {report.model_frames}, "
              f"dead-man {report.deadman_frames} frames; {report.takeovers} takeover(s), {report.hand_backs} "
              f"hand-back(s); tick p50 {tm['p50_ms']:.1f} ms, p99 {tm['p99_ms']:.1f} ms"
              + ("; interrupted (the frames so far are recorded)" if report.interrupted else ""))
    return 130 if report.interrupted else 0
