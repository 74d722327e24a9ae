"""``autoop experiments``: the paper's simulation table and diversity figure."""

from __future__ import annotations

import argparse
import sys

from autoop import scale
from autoop.cli import args as a


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("experiments", help="the paper's simulation table and diversity figure",
                       description="Reproduce the paper's simulation experiments on a dataset.")
    esub = p.add_subparsers(dest="experiment", metavar="EXPERIMENT")
    esub.required = True
    t = esub.add_parser("table", help="train (or reuse) every variant and evaluate them (the paper's table)",
                        description="Trains the transformer baseline, ours (25), w/ dropout, w/o human, w/o commands, "
                                    "ours 50 and ours 75 (reusing finished runs in OUT/runs), evaluates them and the "
                                    "scripted operator in closed loop on the default mood's test split, and writes "
                                    "OUT/table.md and OUT/table.json with the paper's orderings checked.")
    t.add_argument("--data", type=a.InPath("dir", "dataset directory"), required=True, help="dataset directory")
    t.add_argument("--out", type=a.OutPath("dir"), required=True, help="output directory (runs/ and the table)")
    t.add_argument("--config", default="default", help="training config: default, tiny or a JSON file")
    t.add_argument("--steps", type=a.COUNT, default=None, help="training steps per variant (overrides the config)")
    t.add_argument("--seeds", type=a.COUNT, default=3, help="evaluation seeds")
    t.add_argument("--seconds", type=a.SECONDS, default=None, help="cut each rollout to this long (s)")
    t.add_argument("--embodiment", type=a.embodiment(), default="bdx", help="robot to evaluate on")
    t.add_argument("--variants", type=a.NameList(_table_variants, kind="variant"), default=None, help="comma-separated subset of the variants")
    t.add_argument("--train-seed", type=a.SEED, default=0, help="seed of every variant's training (default 0)")
    t.add_argument("--workers", type=a.COUNT, default=None,
                   help="evaluation processes (with --backend ray: the most rollouts in flight)")
    scale.add_arguments(t)
    t.add_argument("--threads", type=a.COUNT, default=1,
                   help="torch threads for training (default 1: on a shared 2-core machine two threads wait for each other)")
    t.set_defaults(func=run_table)
    f = esub.add_parser("fidelity-table", help="the paper's table from fidelity results, over training seeds",
                        description="Puts `autoop fidelity` results (one checkpoint each: one training seed of one "
                                    "variant, all against one cached operator reference) into the paper's table: "
                                    "per variant the mean and SD over training seeds, model - operator with "
                                    "intervals over episodes, the observers, and each of the paper's orderings "
                                    "decided as holds, reversed or undecided (docs/evaluation.md). Writes "
                                    "OUT/table.md and OUT/table.json.")
    f.add_argument("--variant", dest="variants", type=a.variant_results, action="append", required=True,
                   metavar="NAME=RESULT[,RESULT...]",
                   help="a variant and its fidelity results, one per training seed or one that ran several "
                        "seeds' checkpoints (repeat for each variant; seed i of each variant, in the order "
                        "given, is paired with seed i of the others); VARIANT+TAG is another "
                        "recipe of that variant (ours+hc=...), a row beside the paper's")
    f.add_argument("--compare", dest="compare", type=a.compare_pair, action="append", default=[],
                   metavar="A,B", help="also report A - B (two --variant names) on FAE, MSD, walk fraction and "
                                       "the mean |FAE gap| over moods, with intervals over episodes and seed pairs")
    f.add_argument("--out", type=a.OutPath("dir"), required=True, help="folder for table.md and table.json")
    f.add_argument("--mood", type=a.mood(("all",)), default="default",
                   help="the mood the table is of (default: default, as the paper's; all: every mood pooled)")
    f.add_argument("--embodiment", type=a.embodiment(), default="bdx")
    f.set_defaults(func=run_fidelity_table)
    d = esub.add_parser("diversity", help="the diversity figure: K runs from one start with a fixed human",
                        description="Runs the model K times (one seed each) from the same start with a person standing "
                                    "still, and overlays the robot's x-y paths in a PNG.")
    d.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), default=None,
                   help="run directory of a trained model (leave out with --operators: the operators' own figure)")
    d.add_argument("--operators", type=a.operators(), default=None,
                   help="without --checkpoint: draw the reference operators instead (scripted, or a population: "
                        "one of its operators per seed)")
    d.add_argument("--out", type=a.OutPath("dir"), required=True, help="folder for the PNG")
    d.add_argument("--embodiment", type=a.embodiment(), default="bdx")
    d.add_argument("--runs", type=a.COUNT, default=8, help="K, rollouts (seeds 0..K-1)")
    d.add_argument("--seconds", type=a.SECONDS, default=8.0, help="length of each rollout (s)")
    d.add_argument("--mood", type=a.mood(), default="default")
    a.add_runtime_options(d)
    d.set_defaults(func=run_diversity)


def _table_variants() -> list[str]:
    from autoop.eval.experiments import TABLE_ROWS

    return [v for v, _ in TABLE_ROWS]


def run_fidelity_table(args: argparse.Namespace) -> int:
    import json

    from autoop.eval.fidelity_table import fidelity_table, markdown

    results: dict[str, list[str]] = {}
    for name, dirs in args.variants:
        if name in results:
            print(f"autoop experiments fidelity-table: variant {name!r} is given twice", file=sys.stderr)
            return 2
        results[name] = dirs
    doc = fidelity_table(results, embodiment=args.embodiment, mood=args.mood, compare=args.compare)
    args.out.mkdir(parents=True, exist_ok=True)
    md = markdown(doc)
    (args.out / "table.md").write_text(md)
    (args.out / "table.json").write_text(json.dumps(doc, indent=1))
    print(md)
    return 0


def run_table(args: argparse.Namespace) -> int:
    import torch

    from autoop.eval.experiments import paper_table

    backend = scale.from_args(args)
    torch.set_num_threads(args.threads)
    paper_table(args.data, args.out, config=args.config, seeds=args.seeds, steps=args.steps,
                embodiment=args.embodiment, seconds=args.seconds, variants=args.variants, workers=args.workers,
                train_seed=args.train_seed, log=lambda s: print(s, file=sys.stderr), backend=backend)
    print((args.out / "table.md").read_text())
    return 0


def run_diversity(args: argparse.Namespace) -> int:
    import json

    from autoop.eval.evaluate import runtime_config
    from autoop.eval.experiments import diversity
    from autoop.model import load_checkpoint

    if (args.checkpoint is None) == (args.operators is None):
        print("autoop experiments diversity: give --checkpoint (a model's figure) or --operators (the operators' "
              "own), one of the two", file=sys.stderr)
        return 2
    if args.checkpoint is not None:
        a.check_runtime_options(args, load_checkpoint(args.checkpoint)[0].config, args.checkpoint)
    elif any(v is not None for v in a.runtime_overrides(args).values()):
        print("autoop experiments diversity: the runtime options (--discrete, --mode-hold, ...) are a model's; "
              "with --operators there is none to give them to", file=sys.stderr)
        return 2
    path = diversity(args.checkpoint, args.out, embodiment=args.embodiment, runs=args.runs, seconds=args.seconds,
                     mood=args.mood, runtime=runtime_config(**a.runtime_overrides(args)),
                     operators=args.operators or "scripted")
    print(path)
    d = json.loads(path.with_suffix(".json").read_text())
    fd = d["final_distance_m"]
    print(f"walk fraction {d['walk_fraction']:.2f}; {d['left_start']} of {d['runs']} runs leave the start; final "
          f"distance to the person {fd['mean']:.2f} m ({fd['min']:.2f}-{fd['max']:.2f}); final-position SD x, y "
          f"{d['final_position_sd_m'][0]:.2f}, {d['final_position_sd_m'][1]:.2f} m")
    return 0
