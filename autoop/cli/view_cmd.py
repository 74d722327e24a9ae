"""``autoop view``: a recorded episode (or an ``.rrd`` written by ``autoop eval --rrd``) in Rerun's viewer."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autoop.cli import args as a
from autoop.errors import AutoOpError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "view", help="an episode or an evaluation rollout on a Rerun timeline (viewer, or an .rrd file)",
        description="Writes a recorded episode as a Rerun recording: the person and the robot in 3D (poses, the "
                    "capture volume, the paths), the 10 channels, mode and behavior events, the tracked flag, "
                    "on one timeline (docs/recording-format.md). Opens Rerun's viewer on it where a display "
                    "exists (DISPLAY or WAYLAND_DISPLAY set); elsewhere, open the file with `rerun FILE.rrd`. "
                    "SOURCE may also be an .rrd file (autoop eval --rrd): it is opened as it is.",
    )
    p.add_argument("source", type=a.InPath("any", "dataset directory or .rrd file"),
                   help="dataset directory, or an .rrd file to open")
    p.add_argument("--episode", type=a.NON_NEGATIVE_COUNT, default=0, help="episode index in the dataset (default 0)")
    p.add_argument("--out", type=a.OutPath("file"), default=None,
                   help="the .rrd file to write (default: DATASET-NAME_episodeN.rrd here)")
    p.add_argument("--no-viewer", action="store_true", help="only write the file, even where a display exists")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from autoop.view import has_display, open_viewer

    source = Path(args.source)
    if source.is_file():
        if source.suffix != ".rrd":
            raise AutoOpError(f"{source}: expected a dataset directory or an .rrd file")
        if args.out is not None or args.episode != 0:
            raise AutoOpError(f"{source} is an .rrd file already: --episode and --out apply to a dataset")
        from autoop.view import check_rrd

        check_rrd(source)
        path = source
    else:
        from autoop.data.store import Dataset
        from autoop.view import from_episode, write_rrd

        if not (source / "meta" / "info.json").is_file():
            raise AutoOpError(f"{source}: not an AutoOp dataset (no meta/info.json) nor an .rrd file")
        ds = Dataset.open(source)
        out = args.out if args.out is not None else Path(f"{source.resolve().name}_episode{args.episode}.rrd")
        if out.suffix != ".rrd":
            raise AutoOpError(f"--out: expected a file name ending in .rrd, got {str(out)!r}")
        ep = ds.episode(args.episode)
        quarantined = ds.quarantine.get(args.episode)
        info = {"dataset": str(source), "episode": args.episode}
        if quarantined is not None:
            info["quarantine"] = quarantined
        path = write_rrd(from_episode(ep, f"episode {args.episode} of {source.resolve().name}", info), out)
        print(f"rrd: {path}")
    if has_display() and not args.no_viewer:
        open_viewer(path)
        print(f"viewer: started on {path}", file=sys.stderr)
    else:
        print(f"open it with: rerun {path}", file=sys.stderr)
    return 0
