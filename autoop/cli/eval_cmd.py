"""``autoop eval``: closed-loop evaluation of a checkpoint against the scripted operator in MuJoCo."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from autoop import scale
from autoop.cli import args as a
from autoop.cli.output import print_json, table
from autoop.errors import AutoOpError


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "eval", help="closed-loop evaluation in MuJoCo (FAE, TE, MSD, falls...)",
        description="Replays the recorded human motion of each test episode while the model drives the robot "
                    "through its adapter in MuJoCo; the scripted operator runs through the same loop as the "
                    "expert-operator reference. Metrics are mean +- std over seeds, per mood (docs/evaluation.md).",
    )
    p.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), default=None, help="run directory of a trained model "
                   "(omit to evaluate the scripted operator only)")
    p.add_argument("--embodiment", type=a.embodiment(("all",)), default="bdx", help="robot name, or 'all' for every registered one")
    p.add_argument("--data", type=a.InPath("dir", "dataset directory"), required=True, help="dataset whose episodes are replayed")
    p.add_argument("--split", default="test", choices=["train", "test", "all"],
                   help="episodes to replay (default test; imported episodes count as train unless imported "
                        "with --split test)")
    p.add_argument("--mood", type=a.mood(("all",)), default="default", help="a mood, or 'all'")
    p.add_argument("--seeds", type=a.COUNT, default=3, help="seeds per episode (0..S-1)")
    p.add_argument("--seconds", type=a.SECONDS, default=None, help="cut each rollout to this long (s)")
    p.add_argument("--no-scripted", action="store_true", help="skip the scripted-operator reference")
    p.add_argument("--operators", type=a.operators(), default="scripted",
                   help="who the reference rows (policy 'scripted') are: the scripted operator (default) or a "
                        "population's operators (multimodal: one drawn per episode and seed), for a checkpoint "
                        "trained on `autoop data collect --operators` data")
    a.add_runtime_options(p)
    p.add_argument("--workers", type=a.COUNT, default=None, help="processes (default: the available cores; with "
                   "--backend ray: the most rollouts in flight, default as many as the cluster's CPUs)")
    p.add_argument("--batch", type=a.COUNT, default=None,
                   help="the seeds of an episode run together in a worker, up to this many, their plans made "
                        "in one batched model call (default 8; 1: each alone). The numbers do not depend on "
                        "--workers; another --batch changes them only by float rounding")
    scale.add_arguments(p)
    p.add_argument("--json", action="store_true", help="print the report as JSON")
    p.add_argument("--out", type=a.OutPath("dir"), default=None, help="write eval.json, eval.md and trajectory PNGs here")
    p.add_argument("--video", type=a.OutPath("file"), default=None,
                   help="also render the first rollout (first episode, seed 0) with the human to this MP4")
    p.add_argument("--rrd", type=a.OutPath("dir"), default=None,
                   help="write each seed-0 rollout as a Rerun recording here, POLICY_EMBODIMENT_episodeI_seed0.rrd "
                        "(open with `rerun FILE` or `autoop view FILE`); with --video, the first one holds the video")
    p.set_defaults(func=run)


def _fmt(ms: list[float], digits: int = 2) -> str:
    return f"{ms[0]:.{digits}f} +- {ms[1]:.{digits}f}"


def markdown(summary: dict) -> str:
    head = ("| policy | embodiment | mood | FAE [deg] | TE [m] | MSD | falls | behaviors/min | mode switches/min "
            "| walk fraction | closest [m] | untracked | policy ms/tick | real-time factor |")
    lines = [head, "|" + "---|" * 14]
    for policy, per_emb in summary.items():
        for emb, per_mood in per_emb.items():
            for mood, s in per_mood.items():
                lines.append(f"| {Path(policy).name if policy != 'scripted' else policy} | {emb} | {mood} | "
                             f"{_fmt(s['fae_deg'])} | {_fmt(s['te_m'])} | {_fmt(s['msd'])} | {_fmt(s['fell'])} | "
                             f"{_fmt(s['behaviors_per_min'], 1)} | {_fmt(s['mode_switches_per_min'], 1)} | "
                             f"{_fmt(s['walk_fraction'])} | {_fmt(s['closest_m'])} | {s['untracked_fraction'][0]:.2f} | {s['policy_ms_per_tick'][0]:.2f} | "
                             f"{s['real_time_factor'][0]:.1f}x |")
    return "\n".join(lines)


def falls_line(rows: list[dict]) -> str:
    """Which rollouts fell and when ("" if none did): a fall is reported, never only averaged."""
    fallen = [r for r in rows if r["fell"]]
    if not fallen:
        return ""
    where = "; ".join(f"{Path(r['policy']).name if r['policy'] != 'scripted' else r['policy']} on {r['embodiment']}, "
                      f"episode {r['episode']}, seed {r['seed']}, at {r['fall_time']:.2f} s" for r in fallen)
    return (f"{len(fallen)} of {len(rows)} rollouts fell: {where} (their metrics cover the frames before the "
            "fall)")


def _video(args: argparse.Namespace, policy: str, embodiment: str, moods: list[str], rt) -> None:
    """The first rollout (first episode, seed 0) to ``args.video``, rendered in a fresh process (offscreen
    GL needs its back end chosen before mujoco is imported, and the evaluation has imported it)."""
    from autoop.data.store import Dataset
    from autoop.eval.evaluate import select_episodes
    from autoop.video import VideoJob, render_videos

    ds = Dataset.open(args.data)
    job = VideoJob(str(args.data), select_episodes(ds, args.split, moods)[0], policy, embodiment, args.seconds,
                   (640, 480), str(args.video), rt)
    error = render_videos([job])[0]
    if error is not None:
        raise AutoOpError(error)
    print(f"video: {args.video}", file=sys.stderr)


def rrd_name(row: dict) -> str:
    """The file name of a rollout's recording: ``POLICY_EMBODIMENT_episodeI_seedS.rrd``."""
    policy = Path(row["policy"]).name if row["policy"] != "scripted" else row["policy"]
    return f"{policy}_{row['embodiment']}_episode{row['episode']}_seed{row['seed']}.rrd"


def _rrd(args: argparse.Namespace, rows: list[dict], first_policy: str, first_embodiment: str) -> None:
    """The kept (seed-0) rollouts to ``args.rrd``, one .rrd each; the ``--video`` MP4 goes with the rollout it
    shows (the first episode's, seed 0, of the first policy and embodiment: the video re-runs it alone, so
    with a model it may differ from the batched evaluation's by float rounding)."""
    from autoop.view import RrdOptions, from_rollout, write_rrd

    args.rrd.mkdir(parents=True, exist_ok=True)
    kept = [r for r in rows if r.get("_rollout") is not None]
    first = next((r for r in kept if r["policy"] == first_policy and r["embodiment"] == first_embodiment), None)
    for row in kept:
        name = rrd_name(row)
        title = f"{Path(row['policy']).name} on {row['embodiment']}, episode {row['episode']}, seed {row['seed']}"
        info = {"data": str(args.data), "embodiment": row["embodiment"], "episode": row["episode"],
                "checkpoint": row["policy"]}
        video = args.video if (row is first and args.video is not None) else None
        write_rrd(from_rollout(row["_rollout"], title, info), args.rrd / name, RrdOptions(video=video))
    print(f"rrd: {len(kept)} recording(s) in {args.rrd} (open with: rerun FILE.rrd)", file=sys.stderr)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from autoop.eval.evaluate import DEFAULT_BATCH, SCRIPTED, evaluate, runtime_config, usable_embodiments
    from interface import MOODS

    backend = scale.from_args(args)
    names, skipped = usable_embodiments(None if args.embodiment == "all" else (args.embodiment,))
    if args.embodiment != "all" and skipped:
        raise AutoOpError(f"embodiment {args.embodiment!r} cannot be built here: {skipped[args.embodiment]}")
    for n, why in skipped.items():  # 'all': evaluate the robots that can be built, say which cannot
        print(f"autoop: skipping embodiment {n!r}: {why}", file=sys.stderr)
    moods = list(MOODS) if args.mood == "all" else [args.mood]
    policies = []
    if args.checkpoint is not None:
        from autoop.model import load_checkpoint

        model, _ = load_checkpoint(args.checkpoint)  # refuse a bad checkpoint before starting workers
        a.check_runtime_options(args, model.config, args.checkpoint)
        policies.append(str(args.checkpoint))
    if not args.no_scripted:
        policies.append(SCRIPTED)
    if not policies:
        raise AutoOpError("nothing to evaluate: give --checkpoint or drop --no-scripted")

    def bar(results, total):
        return tqdm(results, total=total, desc="rollouts", unit="rollout", file=sys.stderr, disable=args.json)

    rt = runtime_config(**a.runtime_overrides(args))
    report = evaluate(args.data, policies, names, split=args.split, moods=moods, seeds=args.seeds,
                      seconds=args.seconds, runtime=rt, workers=args.workers, progress=bar,
                      keep_rollouts=args.out is not None or args.rrd is not None, backend=backend,
                      batch=DEFAULT_BATCH if args.batch is None else args.batch, operators=args.operators)
    from autoop.eval.evaluate import transfer_notes

    notes = transfer_notes(names)
    if args.out is not None:
        from autoop.eval.plots import plot_trajectories

        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "eval.json").write_text(json.dumps({**report.to_dict(), "operators": args.operators,
                                                        "not_transferred": notes}, indent=2))
        md = markdown(report.summary) + "\n"
        if falls_line(report.rows):
            md += "\n" + falls_line(report.rows) + "\n"
        for name, lines in notes.items():
            md += f"\nNot transferred to {name}: " + ("; ".join(lines) if lines else "nothing (every channel and behavior)") + "\n"
        (args.out / "eval.md").write_text(md)
        groups: dict[tuple[str, str], list] = {}
        for row in report.rows:
            if row.get("_rollout") is not None:
                groups.setdefault((row["policy"], row["embodiment"]), []).append(row["_rollout"])
        for (policy, emb), rs in groups.items():
            name = Path(policy).name if policy != SCRIPTED else policy
            plot_trajectories(rs[:9], args.out / f"trajectories_{name}_{emb}.png", f"{name} on {emb}, seed 0")
    if args.video is not None:
        _video(args, policies[0], names[0], moods, rt)
    if args.rrd is not None:
        _rrd(args, report.rows, policies[0], names[0])
    if args.json:
        print_json({**report.to_dict(), "operators": args.operators, "not_transferred": notes})
        return 0
    rows = []
    for policy, per_emb in report.summary.items():
        for emb, per_mood in per_emb.items():
            for mood, s in per_mood.items():
                rows.append([Path(policy).name if policy != SCRIPTED else policy, emb, mood, _fmt(s["fae_deg"], 1),
                             _fmt(s["te_m"]), _fmt(s["msd"]), f"{s['fell'][0]:.2f}",
                             f"{s['behaviors_per_min'][0]:.1f}", f"{s['walk_fraction'][0]:.2f}",
                             f"{s['closest_m'][0]:.2f}", f"{s['real_time_factor'][0]:.1f}x"])
    print(table(["policy", "embodiment", "mood", "FAE deg", "TE m", "MSD", "falls", "beh/min", "walk", "closest m",
                 "RTF"], rows))
    if falls_line(report.rows):
        print("\n" + falls_line(report.rows))
    if args.operators != "scripted" and not args.no_scripted:
        print(f"\nthe 'scripted' rows are the {args.operators} population's operators, one drawn per episode and seed")
    for name, lines in notes.items():
        if lines:
            print(f"\nnot transferred to {name}:\n  " + "\n  ".join(lines))
    return 0
