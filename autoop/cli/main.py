"""Entry point of the ``autoop`` command: one parser, one module per command group."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from autoop import __version__
from autoop.cli import (
    calibrate_cmd,
    data_cmd,
    defaults_cmd,
    embodiment_cmd,
    eval_cmd,
    experiments_cmd,
    fidelity_cmd,
    play_cmd,
    schema_cmd,
    study_cmd,
    teleop_cmd,
    train_cmd,
    view_cmd,
)
from autoop.cli.args import Parser, UsageError, check_args
from autoop.cli.demo_cmd import add_parser as add_demo_parser
from autoop.errors import AutoOpError
from interface import InterfaceError
from studies.errors import StudyError


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="autoop",
        description="AutoOp: autonomous human-robot interaction by operator imitation.",
    )
    parser.add_argument("--version", action="version", version=f"autoop {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    schema_cmd.add_parser(sub)
    data_cmd.add_parser(sub)
    embodiment_cmd.add_parser(sub)
    train_cmd.add_parser(sub)
    calibrate_cmd.add_parser(sub)
    defaults_cmd.add_parser(sub)
    eval_cmd.add_parser(sub)
    experiments_cmd.add_parser(sub)
    fidelity_cmd.add_parser(sub)
    study_cmd.add_parser(sub)
    view_cmd.add_parser(sub)
    teleop_cmd.add_parser(sub)
    play_cmd.add_parser(sub)
    add_demo_parser(sub)
    return parser


def parse_args(argv: Sequence[str] | None = None) -> argparse.Namespace:
    """The parsed command line, every value checked (autoop/cli/args.py) before any work: a bad one raises
    :class:`autoop.cli.args.UsageError` (exit code 2) after printing ``autoop: error: OPTION: ...``."""
    parser = build_parser()
    args = parser.parse_args(argv)
    check_args(parser, args)
    return args


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = parse_args(argv)
    except UsageError:  # the message is on stderr
        return 2
    try:
        return int(args.func(args) or 0)
    except (AutoOpError, InterfaceError, StudyError) as e:
        print(f"autoop: error: {e}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head` and the like
        sys.stderr.close()
        return 0
    except KeyboardInterrupt:
        print("autoop: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
