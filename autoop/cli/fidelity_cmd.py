"""``autoop fidelity``: the fidelity benchmark (docs/fidelity.md)."""

from __future__ import annotations

import argparse
import json
import sys

from autoop import scale
from autoop.cli import args as a
from autoop.errors import AutoOpError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "fidelity", help="benchmark how faithfully checkpoints imitate the operator (held-out set, paired)",
        description="The fidelity benchmark: checkpoints and the scripted operator drive every embodiment on the "
                    "held-out set's human motion (built on first use: 70 minutes of fresh simulated interaction, "
                    "five moods and four kinds of held-out people) with the same seeds; per mood, paired model - "
                    "operator differences with bootstrap intervals over episodes, a robot that stands still as "
                    "the trivial reference, the worst seed, falls, behaviors, and the study observers (mood "
                    "recognition, operator-vs-model discriminator). Several --checkpoint are the training seeds "
                    "of one recipe. Writes fidelity.json, fidelity.md, fidelity.png and rollouts.jsonl.",
    )
    p.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), action="append", default=None,
                   help="run directory of a trained model; repeat for the training seeds of one recipe "
                        "(default: the shipped autoop/checkpoints/default)")
    p.add_argument("--set", type=a.OutPath("dir"), default="fidelity-v1",
                   help="the held-out set's folder (default ./fidelity-v1): fidelity-v1 is built there if absent; "
                        "a set already there is used whatever its version (the results name it)")
    p.add_argument("--out", type=a.OutPath("dir"), required=True, help="folder for the results (refused if it holds some)")
    p.add_argument("--embodiment", type=a.embodiment(("all",)), default="all", help="robot name, or 'all' (default) for every one built here")
    p.add_argument("--seeds", type=a.COUNT, default=2, help="evaluation seeds per episode (default 2)")
    a.add_runtime_options(p)
    p.add_argument("--no-observers", action="store_true", help="skip mood recognition and the discriminator")
    p.add_argument("--operators", type=a.operators(), default="scripted",
                   help="the reference the checkpoints are paired with: scripted (default), or a population of "
                        "named operators (multimodal: one drawn per episode and seed), for checkpoints trained on "
                        "`autoop data collect --operators` data")
    p.add_argument("--no-cache", action="store_true", help="run the scripted operator again, not from the cache")
    p.add_argument("--workers", type=a.COUNT, default=None, help="processes (default: the available cores)")
    scale.add_arguments(p)
    p.add_argument("--json", action="store_true", help="print fidelity.json instead of the markdown")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    import time

    from tqdm import tqdm

    from autoop.eval.evaluate import runtime_config, usable_embodiments
    from autoop.eval.fidelity import run_fidelity
    from autoop.eval.fidelity_report import figure, markdown
    from autoop.eval.fidelity_set import FIDELITY_V1, SET_FILE, build_set, open_set
    from autoop.eval.fidelity_stats import DISCRIMINATOR_WINDOW_S, MOOD_WINDOW_S, summarize
    from autoop.hri.population import check_operators
    from autoop.model import default_checkpoint, load_checkpoint

    t0 = time.perf_counter()
    check_operators(args.operators)
    if args.out.exists() and any(args.out.iterdir()):
        raise AutoOpError(f"{args.out}: already holds files; choose a new --out (nothing is overwritten)")
    checkpoints = [str(c) for c in (args.checkpoint or [default_checkpoint()])]
    if len(set(checkpoints)) != len(checkpoints):
        raise AutoOpError("--checkpoint: the same checkpoint twice (each is one training seed)")
    for c in checkpoints:
        model, _ = load_checkpoint(c)  # refuse a bad checkpoint before any rollout
        a.check_runtime_options(args, model.config, c)
    names, skipped = usable_embodiments(None if args.embodiment == "all" else (args.embodiment,))
    if args.embodiment != "all" and skipped:
        raise AutoOpError(f"embodiment {args.embodiment!r} cannot be built here: {skipped[args.embodiment]}")
    for n, why in skipped.items():
        print(f"autoop: skipping embodiment {n!r}: {why}", file=sys.stderr)
    backend = scale.from_args(args)

    def bar(desc: str):
        return lambda results, total: tqdm(results, total=total, desc=desc, unit="item", file=sys.stderr,
                                           disable=args.json)

    if (args.set / SET_FILE).exists():  # a set built before (any version: the results name it and its hash)
        fset = open_set(args.set)
    else:
        fset = build_set(args.set, FIDELITY_V1, workers=args.workers, progress=bar("building the held-out set"))
    rt = runtime_config(**a.runtime_overrides(args))
    result = run_fidelity(fset, checkpoints, names, args.seeds, rt, args.workers, bar("rollouts"), backend,
                          use_cache=not args.no_cache, operators=args.operators)
    # windows of a study trial, shorter on a set of short episodes (a third of one)
    third = fset.spec.episode_seconds / 3
    doc = summarize(result, with_observers=not args.no_observers, mood_window_s=min(MOOD_WINDOW_S, third),
                    discriminator_window_s=min(DISCRIMINATOR_WINDOW_S, third))
    doc["total_wall_s"] = round(time.perf_counter() - t0, 1)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "fidelity.json").write_text(json.dumps(doc, indent=1))
    (args.out / "rollouts.jsonl").write_text("".join(json.dumps(r) + "\n" for r in result.rows))
    md = markdown(doc) + f"\nTotal wall time: {doc['total_wall_s']:g} s.\n"
    (args.out / "fidelity.md").write_text(md)
    figure(doc, args.out / "fidelity.png")
    if args.json:
        print(json.dumps(doc, indent=1))
    else:
        print(md)
    return 0
