"""``autoop train``: train (or resume) a command model on a dataset."""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from autoop.cli import args as a
from autoop.cli.output import print_json
from autoop.train.config import load_train_config


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "train", help="train the command model on a dataset",
        description="Train the diffusion command model (docs/model.md) on the train split of a dataset, with a "
                    "seeded validation cut, and write the run (EMA weights, config, training state, history, "
                    "loss curve) to OUT. Ctrl-C saves the state at the last finished step; the same command "
                    "resumes it. Other data or settings into an existing run are refused.",
    )
    p.add_argument("--data", type=a.InPath("dir", "dataset directory"), required=True, help="dataset directory")
    p.add_argument("--out", type=a.OutPath("dir"), required=True, help="run directory")
    p.add_argument("--config", default="default",
                   help="training preset (default, paper, tiny) or a JSON file of TrainConfig fields (key 'preset' "
                        "picks the base preset)")
    p.add_argument("--variant", type=a.VARIANT, default="ours",
                   help="model variant: ours, transformer, w_dropout, wo_human, wo_commands, ours50, ours75 "
                        "(docs/model.md, 'Variants'; default ours)")
    p.add_argument("--seed", type=a.SEED, default=0, help="seeds the split, the initialization and every draw")
    p.add_argument("--steps", type=a.COUNT, default=None, help="total optimizer steps (overrides the config)")
    p.add_argument("--extra-windows", type=a.InPath("file"), action="append", default=None,
                   help="a file of label windows to add to the training windows (a DAgger round of "
                        "`autoop data dagger`); repeat for several rounds")
    p.add_argument("--condition-operator", action="store_true",
                   help="condition the model on the operator id of each episode, beside the mood (the data needs "
                        "two operators or more; `autoop eval --as-operator ID` then imitates one of them)")
    p.add_argument("--threads", type=a.COUNT, default=None,
                   help="CPU threads for torch (default: torch's choice; 1 is faster on a busy machine)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.set_defaults(func=run_train)


def _note_human_only(data: Path) -> None:
    """Say on stderr which human-only episodes training left out (they have no operator commands)."""
    from autoop.data.human_only import human_only_episodes
    from autoop.data.store import Dataset

    left = human_only_episodes(Dataset.open(data))
    if left:
        print(f"autoop train: left out {len(left)} human-only episode(s) of {data} (episodes "
              f"{', '.join(map(str, left))}: a person's motion with no operator commands to imitate; "
              "`autoop eval` replays them)", file=sys.stderr)


def run_train(args: argparse.Namespace) -> int:
    from autoop.train.trainer import train

    config = load_train_config(args.config)
    if args.steps is not None:
        config = dataclasses.replace(config, steps=args.steps)
    if args.extra_windows:
        config = dataclasses.replace(config, extra_windows=tuple(str(f) for f in args.extra_windows))
    if args.condition_operator:
        config = dataclasses.replace(config, condition_on_operator=True)
    if args.threads is not None:
        import torch

        torch.set_num_threads(args.threads)
    from autoop.train.distributed import world_from_env

    main = world_from_env().main  # under torchrun: rank 0 reports for all
    if main:
        _note_human_only(args.data)
    result = train(args.data, args.out, config, variant=args.variant, seed=args.seed,
                   progress=not (args.quiet or args.json))
    if not main:
        return 0
    if args.json:
        d = dataclasses.asdict(result)
        d["run_dir"] = str(result.run_dir)
        print_json(d)
        return 0
    if result.start_step >= result.step and result.seconds == 0.0:
        print(f"{result.run_dir}: already trained to step {result.step} (requested {config.steps}); nothing to do")
        return 0
    resumed = f" (resumed from step {result.start_step})" if result.start_step else ""
    line = (f"{result.run_dir}: trained to step {result.step}{resumed} in {result.seconds:.1f} s on "
            f"{result.train_windows} training windows")
    if result.last_train:
        line += f"; train loss {result.last_train['total']:.4f}"
    if result.last_val:
        line += f"; validation loss {result.last_val['total']:.4f} ({result.val_windows} windows)"
    print(line)
    return 0
