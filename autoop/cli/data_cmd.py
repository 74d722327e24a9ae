"""``autoop data``: import logs into datasets and describe datasets."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from autoop import scale
from autoop.cli import args as a
from autoop.cli.output import print_json, progress, table
from autoop.data.csv_log import CsvImportOptions, read_csv_log
from autoop.data.episode import SPLITS
from autoop.data.features import aggregate_stats
from autoop.data.store import Dataset, DatasetWriter, set_quarantine
from autoop.errors import AutoOpError, DatasetError
from interface import BEHAVIOR_NAMES, CHANNEL_NAMES, MODES, MOODS

#: autoop.hri.collect.MIN_EPISODE_SECONDS, restated so that building the parser does not import the simulation.
MIN_EPISODE_SECONDS = 5.0


def _scenarios() -> list[str]:
    from autoop.hri.scenarios import SCENARIOS

    return list(SCENARIOS)


def add_parser(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("data", help="import operator logs and inspect datasets",
                       description="Import operator logs into AutoOp datasets (LeRobotDataset v3) and inspect them.")
    dsub = p.add_subparsers(dest="data_command", metavar="SUBCOMMAND")
    dsub.required = True

    imp = dsub.add_parser(
        "import", help="import CSV logs, resampled to 50 Hz, into a dataset",
        description="Import one or more CSV logs (columns in docs/recording-format.md), resampled to the exact "
                    "50 Hz grid, as episodes appended to the dataset OUT (created if absent). Every file is read "
                    "and checked before anything is written: one bad file writes nothing. --human-only imports "
                    "a person's motion without an operator, for evaluation (docs/evaluation.md).",
    )
    imp.add_argument("csv", nargs="+", type=a.InPath("file"), help="CSV log file(s)")
    imp.add_argument("out", type=a.OutPath("dir"), help="dataset directory")
    imp.add_argument("--mood", choices=MOODS, help="session mood when the file has no mood column (default: default)")
    imp.add_argument("--embodiment", type=a.embodiment(("unknown",)), default="unknown",
                     help="robot the log was recorded on (a registered one, or unknown)")
    imp.add_argument("--operator", default="unknown", help="operator id")
    imp.add_argument("--participant", default="unknown", help="participant id")
    imp.add_argument("--clamp", action="store_true", help="clamp out-of-range channel values (and report counts)")
    imp.add_argument("--max-gap", type=a.SECONDS, default=0.5, help="largest allowed time gap between rows, s")
    imp.add_argument("--human-only", action="store_true",
                     help="human-only tracks (a person's motion, no operator): only time, the human_* head pose and "
                          "optional human_tracked and mood; the robot starts 1.2 m from the person, facing them; "
                          "training leaves them out, evaluation replays them (docs/evaluation.md)")
    imp.add_argument("--split", choices=list(SPLITS), default=None,
                     help="the episodes' split for training and evaluation (default: none stored, which counts as "
                          "train; `autoop eval` replays --split test by default)")
    imp.add_argument("--allow-duplicate", action="store_true",
                     help="import a file whose content (sha256) the dataset holds already, or that is given twice")
    imp.add_argument("--json", action="store_true", help="print the import report as JSON")
    imp.set_defaults(func=run_import)

    col = dsub.add_parser(
        "collect", help="collect simulated operator sessions in MuJoCo",
        description="Closed-loop collection: a simulated person, the scripted operator of each mood and a robot "
                    "in MuJoCo. Resumable: repeat the same command after an interrupt and finished episodes are kept.",
    )
    col.add_argument("--out", type=a.OutPath("dir"), required=True, help="dataset directory")
    col.add_argument("--minutes", type=a.minutes, default="default=8,angry=6,sad=8,shy=7,happy=8",
                     help="minutes per mood, e.g. default=8,angry=6 (default: the paper's Table I)")
    col.add_argument("--seed", type=a.SEED, default=0, help="seeds jobs, participants and the train/test split")
    col.add_argument("--episode-seconds", type=a.at_least(MIN_EPISODE_SECONDS), default=60.0, help="length of one episode, s")
    col.add_argument("--embodiment", type=a.embodiment(), default="bdx", help="robot to record on")
    col.add_argument("--participants", type=a.COUNT, default=6, help="distinct simulated participants")
    col.add_argument("--scenario", type=a.Name(_scenarios, kind="scenario"), default="training",
                     help="kind of simulated people: training (default), outside-ranges, ignores-robot, stands-long, "
                          "passes-close (autoop/hri/scenarios.py)")
    col.add_argument("--operators", type=a.operators(), default="scripted",
                     help="who drives: scripted (default: one scripted operator per mood) or multimodal (named "
                          "operators op_a, op_b, op_c whose reactions differ for the same situation, one per "
                          "episode; autoop/hri/population.py, docs/hri-data.md)")
    col.add_argument("--top-up-rounds", type=a.NON_NEGATIVE_COUNT, default=3,
                     help="rounds of replacement episodes for the seconds robot falls cut short (default 3; 0: none)")
    col.add_argument("--workers", type=a.COUNT, default=None, help="processes (default: the available cores; with "
                     "--backend ray: the most episodes in flight)")
    scale.add_arguments(col)
    col.add_argument("--json", action="store_true", help="print the collection report as JSON")
    col.set_defaults(func=run_collect)

    dag = dsub.add_parser(
        "dagger", help="one DAgger round: a checkpoint drives, the scripted operator labels what it would do",
        description="Closed-loop data aggregation: the checkpoint drives the robot in MuJoCo with a simulated "
                    "person reacting to it; a shadow scripted operator of each mood takes the model's commands as "
                    "its own and labels, every --label-every frames, the next N frames it would have sent. "
                    "Writes the label windows to OUT (.npz) for `autoop train --extra-windows` (autoop/hri/dagger.py).",
    )
    dag.add_argument("--checkpoint", type=a.InPath("any", "checkpoint"), required=True, help="run directory of the model that drives")
    dag.add_argument("--out", type=a.OutPath("file"), required=True, help="window file to write (.npz; never overwritten)")
    dag.add_argument("--minutes", type=a.minutes, default="default=8,angry=6,sad=8,shy=7,happy=8", help="minutes per mood")
    dag.add_argument("--seed", type=a.SEED, default=1, help="seeds the episodes (use seeds no collection used)")
    dag.add_argument("--episode-seconds", type=a.at_least(MIN_EPISODE_SECONDS), default=60.0, help="length of one episode, s")
    dag.add_argument("--embodiment", type=a.embodiment(), default="bdx", help="robot to drive")
    dag.add_argument("--operators", type=a.operators(), default="scripted",
                     help="who labels: scripted (default) or a population (multimodal: one of its operators per "
                          "episode, drawn as `data collect --operators` draws it), for a model trained on its data")
    dag.add_argument("--label-every", type=a.FRAMES, default=5, help="frames between label windows")
    a.add_runtime_options(dag)  # how the driving model's runtime reads it (--discrete, --mode-hold, ...)
    dag.add_argument("--workers", type=a.COUNT, default=None, help="processes (default: the available cores)")
    scale.add_arguments(dag)
    dag.add_argument("--json", action="store_true", help="print the round's report as JSON")
    dag.set_defaults(func=run_dagger)

    plot = dsub.add_parser("plot", help="PNG pictures of a dataset per mood",
                           description="Per-mood x-y trajectories, channel histograms, behavior counts, distance and "
                                       "facing-angle distributions, and a table of per-mood statistics.")
    plot.add_argument("dataset", type=a.InPath("dir", "dataset directory"), help="dataset directory")
    plot.add_argument("--out", type=a.OutPath("dir"), required=True, help="folder for the PNG files")
    plot.add_argument("--json", action="store_true", help="print the per-mood statistics as JSON")
    plot.set_defaults(func=run_plot)

    info = dsub.add_parser("info", help="describe a dataset",
                           description="Episodes, minutes per mood, fps, per-channel stats, behavior counts. "
                                       "Every episode read is checked against the frame-data checksums written "
                                       "with it.")
    info.add_argument("dataset", type=a.InPath("dir", "dataset directory"), help="dataset directory")
    info.add_argument("--json", action="store_true", help="print one JSON object")
    info.add_argument("--check", action="store_true",
                      help="first read every usable episode in full (checksums, frame order, the interface's "
                           "ranges) and list each one that fails; then an error (exit 2) if any did")
    info.set_defaults(func=run_info)

    qua = dsub.add_parser(
        "quarantine", help="set an episode aside (or release it) without touching the rest",
        description="Put an episode of a dataset in quarantine, or release it (--release): training, evaluation, "
                    "`data info`, `data plot` and the dataset's stats leave it out. Nothing is removed or rewritten: "
                    "the event, with its reason, is appended to meta/quarantine.json (docs/robustness.md). "
                    "Without --episode: list the episodes in quarantine and the log.",
    )
    qua.add_argument("--data", type=a.InPath("dir", "dataset directory"), required=True, help="dataset directory")
    qua.add_argument("--episode", type=a.NON_NEGATIVE_COUNT, default=None, help="episode index (see `data info`)")
    qua.add_argument("--why", default=None, help="the reason, kept with the event (required with --episode)")
    qua.add_argument("--release", action="store_true", help="take the episode out of quarantine")
    qua.add_argument("--json", action="store_true", help="print the result as JSON")
    qua.set_defaults(func=run_quarantine)


def _check_human_only_flags(args: argparse.Namespace) -> None:
    """AutoOpError for a flag that means nothing for a human-only track (there is no operator, no channel)."""
    if not args.human_only:
        return
    if args.operator != "unknown":
        raise AutoOpError("--operator: a human-only track has no operator (drop --operator or --human-only)")
    if args.clamp:
        raise AutoOpError("--clamp: a human-only track has no channel values to clamp (drop --clamp or --human-only)")


def run_import(args: argparse.Namespace) -> int:
    _check_human_only_flags(args)
    opts = CsvImportOptions(mood=args.mood, embodiment=args.embodiment, operator=args.operator,
                            participant=args.participant, clamp=args.clamp, max_gap=args.max_gap,
                            human_only=args.human_only, split=args.split)
    episodes, reports = [], []
    for path in progress(args.csv, "reading CSV logs", total=len(args.csv), quiet=args.json):
        ep, rep = read_csv_log(path, opts)
        episodes.append(ep)
        reports.append(rep)
    if not args.allow_duplicate:
        seen: dict[str, str] = {}
        for r in reports:
            if r.sha256 in seen:
                raise AutoOpError(f"{r.file}: the same content as {seen[r.sha256]} ({r.sha256[:19]}...), given twice; "
                                  "nothing written (--allow-duplicate imports it anyway)")
            seen[r.sha256] = r.file
    with DatasetWriter(args.out, robot_type=args.embodiment) as writer:
        if not args.allow_duplicate:  # under the writer's lock: no other import can slip in between
            held = {e.meta.extra.get("source_sha256"): e for e in writer.committed}
            for r in reports:
                if (e := held.get(r.sha256)) is not None:
                    raise AutoOpError(f"{r.file}: already imported into {args.out} as episode {e.index} ({e.meta.source}"
                                      f", the same content: {r.sha256[:19]}...); nothing written (--allow-duplicate "
                                      "imports it again)")
        indices = [writer.add(ep) for ep in episodes]
    result = {"dataset": str(args.out), "episodes": [dict(r.to_dict(), episode_index=i, mood=e.meta.mood)
                                                      for r, i, e in zip(reports, indices, episodes)]}
    if args.json:
        print_json(result)
    else:
        for r, i, e in zip(reports, indices, episodes):
            if r.human_only:
                print(_human_only_line(r, i, e.meta.mood))
                continue
            clamped = sum(r.clamped.values())
            print(f"{r.file}: {r.rows} rows at ~{r.source_rate_hz:.1f} Hz -> episode {i} ({e.meta.mood}), "
                  f"{r.frames} frames at 50 Hz, {r.behavior_events} behavior events"
                  + (f", {r.behavior_events_shifted} shifted by a frame" if r.behavior_events_shifted else "")
                  + (f", {clamped} values clamped {r.clamped}" if clamped else "")
                  + (f", {r.untracked_frames} untracked frames" if r.untracked_frames else "")
                  + (f", split {r.split}" if r.split else ""))
        print(f"wrote {len(episodes)} episode(s) to {args.out}")
    return 0


def _human_only_line(r: Any, index: int, mood: str) -> str:
    """One report line of a human-only import (``r``: a :class:`CsvImportReport`)."""
    sp = r.start_pose
    return (f"{r.file}: {r.rows} rows at ~{r.source_rate_hz:.1f} Hz -> human-only episode {index} ({mood}), "
            f"{r.frames} frames at 50 Hz" + (f", {r.untracked_frames} untracked frames" if r.untracked_frames else "")
            + f", split {r.split or 'train (none stored)'}; robot starts {sp['distance_m']:g} m from the "
              f"person ({sp['side']} side, frame {sp['frame']}), facing them (x {sp['x']:.2f} m, y {sp['y']:.2f} m, "
              f"yaw {sp['yaw']:.2f} rad)")


def run_collect(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from autoop.eval.fidelity_set import reserved_seed
    from autoop.hri.collect import CollectConfig, collect

    if (owner := reserved_seed(args.seed)) is not None:
        raise AutoOpError(f"--seed {args.seed} is the fidelity benchmark's held-out set {owner}: data collected "
                          "with it would put the benchmark's people and motions into training; choose another seed")
    backend = scale.from_args(args)
    cfg = CollectConfig(args.minutes, seed=args.seed, episode_seconds=args.episode_seconds,
                        embodiment=args.embodiment, participants=args.participants,
                        top_up_rounds=args.top_up_rounds, scenario=args.scenario,
                        operators=args.operators)

    def bar(results, total):
        import sys

        return tqdm(results, total=total, desc="collecting episodes", unit="episode", file=sys.stderr,
                    disable=args.json)

    report = collect(args.out, cfg, workers=args.workers, progress=bar, backend=backend)
    if args.json:
        print_json(report.__dict__)
    else:
        print(f"{report.dataset}: {report.collected} new episode(s), {report.already_done} already there, "
              f"{report.planned} planned ({report.top_up_episodes} new top-up episode(s) replacing what falls cut "
              f"short); falls: {len(report.falls)}")
        if report.short_seconds:
            print("still short after the top-up rounds: "
                  + ", ".join(f"{m} {s:.0f} s" for m, s in report.short_seconds.items()))
    return 0


def run_dagger(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from autoop.hri.collect import CollectConfig
    from autoop.hri.dagger import DaggerConfig, collect_round
    from autoop.model import load_checkpoint

    model = load_checkpoint(args.checkpoint)[0]  # a bad checkpoint is refused before any episode
    a.check_runtime_options(args, model.config, args.checkpoint)
    runtime = {k: v for k, v in a.runtime_overrides(args).items() if v is not None}
    episodes = CollectConfig(args.minutes, seed=args.seed, episode_seconds=args.episode_seconds,
                             embodiment=args.embodiment, test_fraction=0.0, operators=args.operators)
    cfg = DaggerConfig(str(args.checkpoint), episodes, label_every=args.label_every, runtime=runtime)

    def bar(results, total):
        import sys

        return tqdm(results, total=total, desc="DAgger episodes", unit="episode", file=sys.stderr, disable=args.json)

    report = collect_round(cfg, args.out, workers=args.workers, progress=bar, backend=scale.from_args(args))
    if args.json:
        print_json(report.__dict__)
    else:
        print(f"{report.out}: {report.windows} label windows from {report.episodes} episodes ({report.falls} falls)")
        for mood, s in report.per_mood.items():
            print(f"  {mood}: model FAE {s['fae_deg']:.1f} deg, walks {s['walk_fraction']:.2f} of the time; the "
                  f"operator's labels walk {s['label_walk_fraction']:.2f}")
    return 0


def run_plot(args: argparse.Namespace) -> int:
    from autoop.data.plot import episodes_by_mood, mood_stats, plot_dataset

    per = episodes_by_mood(Dataset.open(args.dataset))
    files = plot_dataset(per, args.out)
    stats = mood_stats(per)
    if args.json:
        print_json({"files": [str(f) for f in files], "moods": stats})
    else:
        keys = ["episodes", "minutes", "mean_distance_m", "mean_facing_angle_deg", "mean_head_pitch",
                "mean_speed_m_s", "walk_fraction", "behaviors_per_minute"]
        print(table(["mood", *keys], [[m, *(s[k] for k in keys)] for m, s in stats.items()]))
        print("\n".join(str(f) for f in files))
    return 0


def dataset_summary(ds: Dataset) -> dict[str, Any]:
    """Everything ``autoop data info`` reports, as one dict: over the usable episodes (those in quarantine
    are listed under ``quarantined`` and counted nowhere else)."""
    from autoop.data.human_only import is_human_only

    fps = ds.fps
    minutes = dict.fromkeys(MOODS, 0.0)
    counts = dict.fromkeys(MOODS, 0)
    usable = [ds.episodes[i] for i in ds.usable]
    operated = [e.index for e in usable if not is_human_only(e.meta)]
    frames = sum(e.length for e in usable)
    for e in usable:
        minutes[e.meta.mood] += e.length / fps / 60.0
        counts[e.meta.mood] += 1
    summary: dict[str, Any] = {
        "dataset": str(ds.root),
        "codebase_version": ds.info["codebase_version"],
        "fps": fps,
        "episodes": len(usable),
        "frames": frames,
        "minutes": frames / fps / 60.0,
        "minutes_per_mood": minutes,
        "episodes_per_mood": counts,
        "embodiments": sorted({e.meta.embodiment for e in usable}),
        "operators": sorted({e.meta.operator for e in usable}),
        "participants": sorted({e.meta.participant for e in usable}),
        "channels": {},
        "behavior_counts": dict.fromkeys(BEHAVIOR_NAMES[1:], 0),
        "mode_fraction": dict.fromkeys(MODES, 0.0),
        "human_tracked_fraction": None,
        "uncommitted_files": ds.uncommitted,
        "quarantined": [{"episode": i, "source": ds.episodes[i].meta.source, "why": ev["why"], "time": ev["time"]}
                        for i, ev in ds.quarantine.items()],
        "falls": sum(1 for e in usable if e.meta.extra.get("fell")),
        "falls_per_mood": {m: sum(1 for e in usable if e.meta.mood == m and e.meta.extra.get("fell")) for m in MOODS},
        "splits": {s: sum(1 for e in usable if e.meta.extra.get("split") == s) for s in SPLITS},
        "human_only": len(usable) - len(operated),
        "top_up_episodes": sum(1 for e in usable if e.meta.extra.get("top_up", 0)),
        "frame_checksums": {"verified": 0, "unchecked": sum(1 for e in usable if e.checksums is None)},
    }
    if not usable:
        return summary
    tracked = ds.columns(["observation.human_tracked"], episodes=ds.usable)["observation.human_tracked"]
    summary["human_tracked_fraction"] = float(np.mean(tracked))
    summary["frame_checksums"]["verified"] = len(ds.verified.intersection(ds.usable))  # every usable one was read
    if not operated:  # human-only tracks have no operator commands: no channel, mode or behavior statistics
        return summary
    stats = aggregate_stats([ds.episodes[i].stats["action.axes"] for i in operated])
    for i, name in enumerate(CHANNEL_NAMES):
        summary["channels"][name] = {k: stats[k][i] for k in ("mean", "std", "min", "max", "q01", "q99")}
    cols = ds.columns(["action.behavior", "action.mode"], episodes=operated)
    ids, n = np.unique(cols["action.behavior"], return_counts=True)
    for b, c in zip(ids, n):
        if b:
            summary["behavior_counts"][BEHAVIOR_NAMES[int(b)]] = int(c)
    for k, m in enumerate(MODES):
        summary["mode_fraction"][m] = float(np.mean(cols["action.mode"] == k))
    return summary


def check_episodes(ds: Dataset) -> list[dict[str, Any]]:
    """Read every usable episode in full; one ``{"episode", "source", "error"}`` per episode that fails."""
    failed = []
    for i in ds.usable:
        try:
            ds.episode(i)
        except DatasetError as e:
            failed.append({"episode": i, "source": ds.episodes[i].meta.source, "error": str(e)})
    return failed


def run_info(args: argparse.Namespace) -> int:
    ds = Dataset.open(args.dataset)
    if args.check:
        failed = check_episodes(ds)
        if failed:
            if args.json:
                print_json({"dataset": str(ds.root), "checked": len(ds.usable), "failed": failed})
            else:
                for f in failed:
                    print(f"episode {f['episode']} ({f['source']}): {f['error']}")
            raise DatasetError(ds.root, f"{len(failed)} of {len(ds.usable)} usable episode(s) failed the check "
                                        f"(episode {', '.join(str(f['episode']) for f in failed[:10])}"
                                        f"{', ...' if len(failed) > 10 else ''}); the others are intact")
    s = dataset_summary(ds)
    if args.json:
        print_json(s)
        return 0
    print(f"{s['dataset']}: LeRobotDataset {s['codebase_version']}, {s['fps']} fps, {s['episodes']} episodes, "
          f"{s['frames']} frames, {s['minutes']:.2f} min")
    print(table(["mood", "episodes", "minutes"],
                [[m, s["episodes_per_mood"][m], s["minutes_per_mood"][m]] for m in MOODS]))
    print(f"embodiments: {', '.join(s['embodiments']) or '-'}; operators: {', '.join(s['operators']) or '-'}; "
          f"participants: {', '.join(s['participants']) or '-'}")
    if s["channels"]:
        print()
        print(table(["channel", "mean", "std", "min", "max"],
                    [[n, c["mean"], c["std"], c["min"], c["max"]] for n, c in s["channels"].items()]))
        print("\nbehavior events: " + (", ".join(f"{b} {c}" for b, c in s["behavior_counts"].items() if c) or "none"))
        print("mode: " + ", ".join(f"{m} {100 * f:.1f}%" for m, f in s["mode_fraction"].items())
              + f"; human tracked {100 * s['human_tracked_fraction']:.1f}% of frames")
    if s["human_only"]:
        print(f"human-only: {s['human_only']} of {s['episodes']} episodes (a person's motion, no operator: "
              "evaluation replays them, training leaves them out"
              + ("; the channel, behavior and mode statistics are of the others)" if s["channels"] else ")"))
    if any(s["splits"].values()):
        print(f"split: {s['splits']['train']} train / {s['splits']['test']} test episodes"
              + (f" ({s['top_up_episodes']} top-up episodes replace what falls cut short)" if s["top_up_episodes"] else ""))
    print(f"robot falls: {s['falls']}" + (f" ({', '.join(f'{m} {n}' for m, n in s['falls_per_mood'].items() if n)})"
                                         if s["falls"] else ""))
    fc = s["frame_checksums"]
    print(f"frame data: {fc['verified']} episode(s) match their checksums"
          + (f", {fc['unchecked']} written before checksums (unchecked)" if fc["unchecked"] else "")
          + (" (every usable episode read in full: --check)" if args.check else ""))
    if s["quarantined"]:
        print("\nin quarantine (left out of everything above, of training and of evaluation): "
              + "; ".join(f"episode {q['episode']} ({q['source']}): {q['why']}" for q in s["quarantined"]))
    if s["uncommitted_files"]:
        print(f"\nnote: {len(s['uncommitted_files'])} file(s) from an interrupted write are ignored "
              f"(the next write removes them): {', '.join(s['uncommitted_files'])}")
    return 0


def run_quarantine(args: argparse.Namespace) -> int:
    if args.episode is None:
        if args.why is not None or args.release:
            raise AutoOpError("--why and --release need --episode N (without --episode the command lists the "
                              "quarantine)")
        ds = Dataset.open(args.data)
        held = [{"episode": i, "source": ds.episodes[i].meta.source, "why": ev["why"], "time": ev["time"]}
                for i, ev in ds.quarantine.items()]
        if args.json:
            print_json({"dataset": str(args.data), "quarantined": held, "events": ds.quarantine_log})
        elif held:
            print(table(["episode", "source", "since", "why"], [[q["episode"], q["source"], q["time"], q["why"]]
                                                                for q in held]))
        else:
            print(f"{args.data}: no episode in quarantine ({len(ds.quarantine_log)} event(s) in the log)")
        return 0
    if args.why is None:
        raise AutoOpError(f"--why: say why episode {args.episode} is {'released' if args.release else 'set aside'} "
                          "(the reason is kept with the event)")
    event = set_quarantine(args.data, args.episode, not args.release, args.why)
    if args.json:
        print_json({"dataset": str(args.data), "event": event})
    else:
        verb = "released from quarantine" if args.release else "in quarantine"
        print(f"{args.data}: episode {args.episode} {verb} ({event['why']}); meta/quarantine.json holds the log, "
              "no episode was changed")
    return 0
