"""``autoop study``: user studies, run for real or piloted in simulation (docs/studies.md)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from autoop import scale
from autoop.cli import args as a
from autoop.cli.output import print_json, table
from autoop.errors import AutoOpError

#: autoop.model.checkpoint.DEFAULT_CHECKPOINT, restated so that building the parser does not import torch.
DEFAULT_CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "default"


def _default_checkpoint() -> Path | None:
    """The shipped checkpoint when this install has it (its config.json), else None."""
    return DEFAULT_CHECKPOINT if (DEFAULT_CHECKPOINT / "config.json").is_file() else None


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("study", help="user studies: schedules, responses, analysis, reports, simulation",
                       description="Protocols, counterbalanced schedules, append-only response sheets, "
                                   "statistics and reports for the paper's user studies, and scripted "
                                   "observers that pilot them in simulation (docs/studies.md).")
    s = p.add_subparsers(dest="study_command", metavar="STEP")
    s.required = True

    q = s.add_parser("schedule", help="write a counterbalanced schedule for a protocol")
    q.add_argument("study", help="protocol TOML file, or a shipped protocol name (paper)")
    q.add_argument("--participants", type=a.COUNT, default=None, help="default: the protocol's")
    q.add_argument("--seed", type=a.SEED, default=0)
    q.add_argument("--out", type=a.OutPath("dir"), required=True, help="new study directory")
    q.set_defaults(func=_schedule)

    q = s.add_parser("enter", help="type forced-choice answers trial by trial (appends; resumable)")
    q.add_argument("dir", type=a.InPath("dir", "study directory"))
    q.add_argument("--participant", required=True)
    q.add_argument("--no-questionnaire", action="store_true")
    q.set_defaults(func=_enter)

    q = s.add_parser("import", help="validate a sheet filled elsewhere and append it (all rows or none)")
    q.add_argument("dir", type=a.InPath("dir", "study directory"))
    q.add_argument("sheet", type=a.InPath("file", "sheet file"))
    q.add_argument("--kind", choices=["responses", "questionnaire"], default="responses")
    q.set_defaults(func=_import)

    q = s.add_parser("analyze", help="confusion matrices, exact tests, kappa, TOST, Likert statistics")
    q.add_argument("dir", type=a.InPath("dir", "study directory"))
    q.add_argument("--alpha", type=a.ALPHA, default=0.05)
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=_analyze)

    q = s.add_parser("report", help="report.md with tables, sentences and PNG figures")
    q.add_argument("dir", type=a.InPath("dir", "study directory"))
    q.add_argument("--out", type=a.OutPath("file"), required=True, help="the markdown file (PNGs beside it)")
    q.add_argument("--alpha", type=a.ALPHA, default=0.05)
    q.set_defaults(func=_report)

    q = s.add_parser("simulate", help="pilot a protocol with rollouts and scripted observers")
    q.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), default=_default_checkpoint(),
                   help=f"trained run directory (default: {DEFAULT_CHECKPOINT} when present)")
    q.add_argument("--data", type=a.InPath("dir", "dataset directory"), required=True, help="dataset: observer training and replayed humans")
    q.add_argument("--embodiment", type=a.embodiment(("all",)), default="bdx", help="robot name, or 'all'")
    q.add_argument("--protocol", default="paper", help="protocol TOML file or shipped name")
    q.add_argument("--participants", type=a.COUNT, default=8, help="virtual participants")
    q.add_argument("--seconds", type=a.SECONDS, default=20.0, help="trial (rollout) length in s")
    q.add_argument("--episodes", type=a.at_least(2, int), default=None, help="replayed human motions per condition (max)")
    q.add_argument("--window-seconds", type=a.SECONDS, default=10.0, help="discriminator window length in s")
    q.add_argument("--discriminator-features", choices=["all", "motion", "body"], default="all",
                   help="'motion': root path, distance, facing, stand/walk and behaviors only (no commanded "
                        "head/torso/gait channels); 'body': 'motion' and the executed posture of the head body "
                        "and the trunk (docs/studies.md)")
    q.add_argument("--seed", type=a.SEED, default=0)
    q.add_argument("--workers", type=a.COUNT, default=None, help="processes (default: the available cores; with "
                   "--backend ray: the most rollouts in flight)")
    scale.add_arguments(q)
    q.add_argument("--out", type=a.OutPath("dir"), required=True, help="writes OUT/<embodiment>/ study directories")
    q.set_defaults(func=_simulate)

    q = s.add_parser("power", help="power analysis with virtual participants from a target confusion matrix")
    q.add_argument("--target", default="paper-mood",
                   help="paper-mood, paper-operator, or a CSV of rates (header: labels; one row per shown class)")
    q.add_argument("--participants", type=a.counts, default="5,10,20,40", help="comma-separated counts")
    q.add_argument("--repeats", type=a.COUNT, default=None, help="trials per condition and participant "
                   "(default: 2 for paper-operator, else 1)")
    q.add_argument("--margin", type=a.MARGIN, default=None, help="TOST margin (default 0.15 for paper-operator)")
    q.add_argument("--sims", type=a.COUNT, default=1000)
    q.add_argument("--alpha", type=a.ALPHA, default=0.05)
    q.add_argument("--seed", type=a.SEED, default=0)
    q.add_argument("--json", action="store_true")
    q.set_defaults(func=_power)


def _schedule(args: argparse.Namespace) -> int:
    from studies.protocol import load_protocol
    from studies.schedule import make_schedule
    from studies.sheets import write_study

    protocol = load_protocol(args.study)
    schedule = make_schedule(protocol, args.participants, args.seed)
    write_study(args.out, protocol, schedule)
    for block, counts in schedule.order_counts.items():
        note = "" if schedule.balanced(block) else "  (NOT balanced: participants not a multiple of orders)"
        print(f"{block}: {len(counts)} orders, used {', '.join(map(str, counts))} times{note}")
    print(f"{args.out}: {len(schedule.participants)} participants, {len(schedule.trials)} trials, seed {args.seed}")
    return 0


def _enter(args: argparse.Namespace) -> int:
    from studies.entry import enter

    enter(args.dir, args.participant, questionnaire=not args.no_questionnaire)
    return 0


def _import(args: argparse.Namespace) -> int:
    from studies.sheets import import_sheet

    n = import_sheet(args.dir, args.sheet, args.kind)
    print(f"{args.dir}: appended {n} {args.kind} row(s) from {args.sheet}")
    return 0


def _analyze(args: argparse.Namespace) -> int:
    from studies.analyze import analyze_dir
    from studies.report import block_sentences, confusion_table

    result = analyze_dir(args.dir, args.alpha)
    if args.json:
        print_json(result)
        return 0
    for bid, b in result["blocks"].items():
        print(f"== {bid} ({b['kind']})")
        print(confusion_table(b))
        for line in block_sentences(bid, b):
            print(line)
        print()
    rows = [[q["text"], q["n"], q.get("median"), q.get("mean"), q.get("sd"),
             q["wilcoxon"]["p_value"]] for q in result["questionnaire"].values() if q.get("n")]
    if rows:
        print(table(["item", "n", "median", "mean", "sd", "Wilcoxon p"], rows))
    return 0


def _report(args: argparse.Namespace) -> int:
    from studies.analyze import analyze
    from studies.report import write_report
    from studies.sheets import load_study

    study = load_study(args.dir)
    scores = {q.id: [a.score for a in study.answers if a.item == q.id] for q in study.protocol.questions}
    path = write_report(analyze(study, args.alpha), scores, args.out)
    print(f"report: {path}")
    return 0


def _simulate(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    import embodiments as emb_pkg
    from autoop.eval.simulated_study import SimulationConfig, simulate
    from studies.observers import ObserverConfig

    if args.checkpoint is None:
        raise AutoOpError(f"give --checkpoint (no default model at {DEFAULT_CHECKPOINT})")
    from autoop.model import load_checkpoint

    load_checkpoint(args.checkpoint)  # a bad checkpoint is refused before any rollout
    names = tuple(emb_pkg.names()) if args.embodiment == "all" else (args.embodiment,)
    for n in names:
        if n not in emb_pkg.names():
            raise AutoOpError(f"unknown embodiment {n!r}; registered: {', '.join(emb_pkg.names())}")
    if args.participants < 1 or args.seconds <= 0 or args.window_seconds <= 0:
        raise AutoOpError("--participants, --seconds and --window-seconds must be positive")
    if args.episodes is not None and args.episodes < 2:
        raise AutoOpError(f"--episodes must be at least 2 (got {args.episodes}): the scripted observers are "
                          "cross-validated with each replayed human motion held out as a whole")
    cfg = SimulationConfig(str(args.checkpoint), str(args.data), names, args.protocol, args.participants,
                           args.seconds, args.episodes, args.window_seconds, seed=args.seed, workers=args.workers,
                           observer=ObserverConfig(features=args.discriminator_features))

    def bar(results, total):
        return tqdm(results, total=total, desc="rollouts", unit="rollout", file=sys.stderr)

    dirs = simulate(cfg, args.out, progress=bar, backend=scale.from_args(args))
    from studies.analyze import analyze_dir

    for emb, d in dirs.items():
        r = analyze_dir(d)
        for bid, b in r["blocks"].items():
            a = b["accuracy"]
            print(f"{emb} {bid}: {a['k']}/{a['n']} correct ({100 * a['p']:.1f}%, 95% CI "
                  f"[{100 * a['ci'][0]:.1f}, {100 * a['ci'][1]:.1f}])")
        for bid, m in r["simulation"]["operator"].items():
            a = m["accuracy"]
            print(f"{emb} {bid} discriminator cues: {m['top_cues']}")
            print(f"{emb} {bid} discriminator: {a['k']}/{a['n']} windows ({100 * a['p']:.1f}%, 95% CI "
                  f"[{100 * a['ci'][0]:.1f}, {100 * a['ci'][1]:.1f}]), TOST p = {m['equivalence']['p_value']:.3f}")
        print(f"{emb}: {d}")
    return 0


def _power(args: argparse.Namespace) -> int:
    from studies import power as pw

    if args.target == "paper-mood":
        labels, target, repeats, margin = pw.PAPER_MOOD_LABELS, pw.PAPER_MOOD, 1, None
    elif args.target == "paper-operator":
        labels, target, repeats, margin = pw.PAPER_OPERATOR_LABELS, pw.PAPER_OPERATOR, 2, 0.15
    else:
        labels, target = _read_target(Path(args.target))
        repeats, margin = 1, None
    repeats = args.repeats or repeats
    margin = args.margin if args.margin is not None else margin
    counts = args.participants
    try:
        rows = pw.power(target, counts, repeats, args.sims, args.alpha, margin, args.seed)
    except ValueError as e:
        raise AutoOpError(f"{args.target}: {e}") from None
    if args.json:
        from dataclasses import asdict

        print_json({"labels": list(labels), "repeats": repeats, "margin": margin, "rows": [asdict(r) for r in rows]})
        return 0
    print(table(["participants", "trials", "P(all classes > chance)", "P(overall > chance)", "P(equivalent)"],
                [[r.participants, r.trials, r.power_all_classes, r.power_overall, r.power_equivalence]
                 for r in rows]))
    return 0


def _read_target(path: Path):
    import csv

    from studies.sheets import read_csv

    try:
        header = next(csv.reader(path.open(encoding="utf-8")))
    except (OSError, StopIteration) as e:
        raise AutoOpError(f"{path}: cannot read the target matrix: {e}") from None
    rows = []
    for line, row in read_csv(path, header):
        try:
            rows.append([float(row[h]) for h in header])
        except ValueError:
            raise AutoOpError(f"{path}: line {line}: rates must be numbers") from None
    return tuple(header), rows
