"""``autoop calibrate``: fit a checkpoint's discrete-head calibration on windows it did not train on."""

from __future__ import annotations

import argparse

from autoop.cli import args as a
from autoop.cli.output import print_json


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "calibrate", help="fit the mode and behavior heads' calibration (for --discrete calibrated)",
        description="Fit a temperature and per-class offsets of the checkpoint's behavior and mode heads "
                    "(autoop/model/calibration.py) by maximum likelihood on operator-labelled windows the model "
                    "did not train on, so that its presses and mode switches come at the labels' rates; writes "
                    "RUN/calibration.json, which --discrete calibrated then reads. Best windows: a DAgger round "
                    "driven by this checkpoint (`autoop data dagger --checkpoint RUN --seed S`, a seed no "
                    "training used). Window files the checkpoint trained on are refused; of a dataset it "
                    "trained on, only the episodes outside its training split are used.",
    )
    p.add_argument("--checkpoint", type=a.InPath("dir", "run directory"), required=True,
                   help="run directory of a trained model")
    p.add_argument("--windows", type=a.InPath("file"), action="append", default=None,
                   help="a label-window file (`autoop data dagger`); repeat for several")
    p.add_argument("--data", type=a.InPath("dir", "dataset directory"), action="append", default=None,
                   help="a dataset directory (windows every 0.1 s); repeat for several")
    p.add_argument("--heads", choices=["behavior,mode", "behavior"], default="behavior,mode", metavar="HEADS",
                   help="the heads to calibrate: 'behavior,mode' (default: both) or 'behavior'; with 'behavior' "
                        "the calibrated read-out draws the mode as --discrete sample does")
    p.add_argument("--mode-temperature", type=a.TEMPERATURE, default=None, metavar="T",
                   help="hold the mode head's temperature at T and fit only its offsets (1 keeps the head's "
                        "ranking of states; default: fit the temperature too)")
    p.add_argument("--seed", type=a.SEED, default=0, help="seeds the diffusion noise of the heads' passes")
    p.add_argument("--json", action="store_true", help="print the calibration as JSON")
    p.set_defaults(func=run_calibrate)


def run_calibrate(args: argparse.Namespace) -> int:
    from autoop.train.calibrate import calibrate_checkpoint, calibration_lines

    result = calibrate_checkpoint(args.checkpoint, windows=args.windows or (), datasets=args.data or (),
                                  seed=args.seed, heads=tuple(args.heads.split(",")),
                                  mode_temperature=args.mode_temperature)
    if args.json:
        print_json({"path": result.path, "windows_per_source": result.windows_per_source,
                    **result.calibration.to_dict()})
        return 0
    print("\n".join(calibration_lines(result)))
    return 0
