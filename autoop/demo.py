"""``autoop demo``: the main job end to end on embedded defaults, in a few minutes on 2 cores.

Stages (each timed, every number computed in this run):

1. **collect**: a small fresh set of simulated human motions with the scripted operator (every mood), with
   a seed other than the training data's, so all of it is held out from the shipped model's training;
2. **evaluate**: the model zero-shot on every registered embodiment against the scripted operator on every
   episode of that set (split ``all``), then trajectory plots, the diversity figure and what does not
   transfer to each robot;
3. **study**: the paper's protocol piloted with the scripted mood observer and operator discriminator
   (:mod:`autoop.eval.simulated_study`), analysed and reported by :mod:`studies.analyze` and :mod:`studies.report`;
4. **video**: a short MP4 of the model per embodiment;
5. **report**: ``demo.json`` with every number, ``report.md`` and ``report.html`` rendered from it
   (:mod:`autoop.demo_report`).

Measured (2026-12-14, shipped checkpoint, bdx + g1, 2 cores shared with another session's test run, load
about 3): setup 2.3 s, collect 31.2 s, evaluate 63.4 s, study 100.2 s, video 54.0 s; 251 s in all (4 min 13 s
with the process start). ``--quick`` with a tiny checkpoint on bdx: about 25 s.

An embodiment that cannot be built here (the G1 without Unitree's policy, say) is skipped and the report
says why.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

from autoop.errors import AutoOpError

#: The seed the shipped checkpoint's training data was collected with (``autoop data collect --seed 0``).
TRAINING_SEED: int = 0
#: Moods of interface.MOODS (repeated here so the parser needs no import of the interface package).
ALL_MOODS: tuple[str, ...] = ("default", "happy", "sad", "angry", "shy")


@dataclass(frozen=True)
class DemoConfig:
    """Sizes of one demo run. The defaults fit in 5 minutes on 2 cores; :func:`quick_config` is seconds.

    Attributes:
        checkpoint: the model (None: the shipped default checkpoint).
        seed: seeds the fresh collection and the simulated study (not the training data's seed 0).
        minutes_per_mood: minutes of fresh data per mood; episode_seconds: length of one episode.
        eval_moods, eval_seeds, eval_seconds: the closed-loop evaluation (episodes cut to eval_seconds).
        participants, trial_seconds, window_seconds: the simulated study (virtual participants, rollout
            length of one trial, discriminator windows).
        diversity_runs, diversity_seconds: the diversity figure (seeds 0..runs-1, same start, fixed human).
        video_seconds, video_size: one MP4 per embodiment (0 seconds: no video).
        workers: processes for the rollouts.
        embodiments: robots to use (None: every registered one that can be built here).
    """

    checkpoint: Path | None = None
    seed: int = 1
    minutes_per_mood: float = 1.0
    episode_seconds: float = 20.0
    eval_moods: tuple[str, ...] = ("default",)
    eval_seeds: int = 2
    eval_seconds: float = 20.0
    participants: int = 4
    trial_seconds: float = 10.0
    window_seconds: float = 5.0
    diversity_runs: int = 5
    diversity_seconds: float = 5.0
    video_seconds: float = 5.0
    video_size: tuple[int, int] = (320, 240)
    workers: int = 2
    embodiments: tuple[str, ...] | None = None

    def __post_init__(self) -> None:
        positive = {"minutes_per_mood": self.minutes_per_mood, "episode_seconds": self.episode_seconds,
                    "eval_seeds": self.eval_seeds, "eval_seconds": self.eval_seconds,
                    "participants": self.participants, "trial_seconds": self.trial_seconds,
                    "window_seconds": self.window_seconds, "diversity_runs": self.diversity_runs,
                    "diversity_seconds": self.diversity_seconds, "workers": self.workers}
        for name, v in positive.items():
            if not v > 0:
                raise AutoOpError(f"demo: {name} must be positive, got {v!r}")
        if self.video_seconds < 0:
            raise AutoOpError("demo: video_seconds must be >= 0")
        for m in self.eval_moods:
            if m not in ALL_MOODS:
                raise AutoOpError(f"demo: unknown mood {m!r}; known: {', '.join(ALL_MOODS)}")


def quick_config(**overrides: Any) -> DemoConfig:
    """Tiny sizes (seconds of rollouts): for trying the pipeline and for the tests, not for numbers."""
    base = DemoConfig(minutes_per_mood=10 / 60, episode_seconds=5.0, eval_moods=("default",), eval_seeds=2,
                      eval_seconds=3.0, participants=2, trial_seconds=3.0, window_seconds=1.5, diversity_runs=2,
                      diversity_seconds=2.0, video_seconds=1.0, video_size=(160, 128), workers=1)
    return replace(base, **overrides)


@dataclass
class Stages:
    """Wall time of each stage, in run order, and the stage lines on ``stream``."""

    stream: Any = field(default_factory=lambda: sys.stderr)
    seconds: dict[str, float] = field(default_factory=dict)
    total: int = 5

    @contextmanager
    def stage(self, name: str, what: str) -> Iterator[None]:
        print(f"[demo {len(self.seconds) + 1}/{self.total}] {name}: {what}", file=self.stream, flush=True)
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.seconds[name] = round(time.perf_counter() - t0, 1)
        print(f"[demo] {name} done in {self.seconds[name]:.1f} s", file=self.stream, flush=True)


def _bar(desc: str, unit: str) -> Callable[[Iterable[Any], int], Iterable[Any]]:
    from tqdm import tqdm

    def bar(results: Iterable[Any], total: int) -> Iterable[Any]:
        return tqdm(results, total=total, desc=desc, unit=unit, file=sys.stderr, mininterval=1.0)

    return bar


def _checkpoint(cfg: DemoConfig) -> Path:
    from autoop.model import default_checkpoint, load_checkpoint

    path = Path(cfg.checkpoint) if cfg.checkpoint is not None else default_checkpoint()
    load_checkpoint(path)  # refused here, before any rollout
    return path


def collect_stage(out: Path, cfg: DemoConfig) -> dict[str, Any]:
    from autoop.data.store import Dataset
    from autoop.hri.collect import CollectConfig, collect

    cc = CollectConfig(dict.fromkeys(ALL_MOODS, cfg.minutes_per_mood), seed=cfg.seed,
                       episode_seconds=cfg.episode_seconds)
    rep = collect(out, cc, workers=cfg.workers, progress=_bar("collect", "episode"))
    ds = Dataset.open(out)
    splits: dict[str, int] = {}
    for e in ds.episodes:
        splits[str(e.meta.extra.get("split"))] = splits.get(str(e.meta.extra.get("split")), 0) + 1
    return {"dataset": str(out), "seed": cfg.seed, "training_seed": TRAINING_SEED, "episodes": len(ds.episodes),
            "episode_seconds": cfg.episode_seconds, "seconds_per_mood": {k: round(v, 1) for k, v in
                                                                         sorted(rep.seconds_per_mood.items())},
            "falls": len(rep.falls), "splits": splits}


def eval_stage(data: Path, checkpoint: Path, names: list[str], cfg: DemoConfig, figures: Path) -> dict[str, Any]:
    from autoop.eval.evaluate import SCRIPTED, evaluate, transfer_notes
    from autoop.eval.experiments import diversity
    from autoop.eval.plots import plot_trajectories

    report = evaluate(data, [str(checkpoint), SCRIPTED], names, split="all", moods=list(cfg.eval_moods),
                      seeds=cfg.eval_seeds, seconds=cfg.eval_seconds, workers=cfg.workers,
                      progress=_bar("evaluate", "rollout"), keep_rollouts=True)
    plots: dict[str, str] = {}
    for policy in (str(checkpoint), SCRIPTED):
        label = "model" if policy != SCRIPTED else SCRIPTED
        for emb in names:
            first: dict[str, Any] = {}  # the first episode of each mood, seed 0
            for r in report.rows:
                if r["policy"] == policy and r["embodiment"] == emb and r.get("_rollout") is not None:
                    first.setdefault(r["mood"], r["_rollout"])
            png = plot_trajectories(list(first.values()), figures / f"trajectories_{label}_{emb}.png",
                                    f"{label} on {emb}: the first episode of each mood, seed 0")
            plots[f"{label}/{emb}"] = f"{figures.name}/{png.name}"
    div = {}
    for emb in names:
        png = diversity(checkpoint, figures, embodiment=emb, runs=cfg.diversity_runs, seconds=cfg.diversity_seconds)
        div[emb] = f"{figures.name}/{png.name}"
    doc = report.to_dict()
    summary = {("model" if p != SCRIPTED else p): v for p, v in doc["summary"].items()}
    return {"split": "all", "moods": list(cfg.eval_moods), "seeds": cfg.eval_seeds, "seconds": cfg.eval_seconds,
            "rollouts": len(doc["rollouts"]), "falls": sum(int(r["fell"]) for r in doc["rollouts"]),
            "summary": summary, "trajectory_plots": plots, "diversity_plots": div,
            "diversity": {"runs": cfg.diversity_runs, "seconds": cfg.diversity_seconds},
            "not_transferred": transfer_notes(names)}


def study_stage(data: Path, checkpoint: Path, names: list[str], cfg: DemoConfig, out: Path) -> dict[str, Any]:
    from autoop.eval.simulated_study import SimulationConfig, simulate
    from studies.analyze import analyze_dir
    from studies.report import write_report

    sc = SimulationConfig(str(checkpoint), str(data), tuple(names), participants=cfg.participants,
                          seconds=cfg.trial_seconds, window_seconds=cfg.window_seconds, seed=cfg.seed,
                          workers=cfg.workers)
    dirs = simulate(sc, out, progress=_bar("study", "rollout"))
    result = {}
    for emb, d in dirs.items():
        analysis = analyze_dir(d, seed=cfg.seed)
        md = write_report(analysis, {}, Path(d) / "report.md")
        rel = f"{out.name}/{Path(d).name}"
        figs = {bid: f"{rel}/{md.stem}_{bid}_confusion.png" for bid, b in analysis["blocks"].items() if b["trials"]}
        result[emb] = {"dir": str(d), "report": f"{rel}/report.md", "confusion_plots": figs,
                       "analysis": analysis}
    return {"participants": cfg.participants, "trial_seconds": cfg.trial_seconds,
            "window_seconds": cfg.window_seconds, "per_embodiment": result}


def video_stage(data: Path, checkpoint: Path, names: list[str], cfg: DemoConfig, out: Path) -> dict[str, Any]:
    """One MP4 per embodiment, rendered in parallel spawned processes; ``{"files": ..., "errors": ...}``."""
    from autoop.data.store import Dataset
    from autoop.eval.evaluate import select_episodes
    from autoop.video import VideoJob, render_videos

    episode = select_episodes(Dataset.open(data), "all", ["default"])[0]
    out.mkdir(parents=True, exist_ok=True)
    jobs = [VideoJob(str(data), episode, str(checkpoint), emb, cfg.video_seconds, cfg.video_size,
                     str(out / f"video_{emb}.mp4")) for emb in names]
    errors = render_videos(jobs, cfg.workers)
    files, failed = {}, {}
    for job, err in zip(jobs, errors):
        if err is None:
            files[job.embodiment] = f"{out.name}/{Path(job.path).name}"
            print(f"[demo] video: {job.path}", file=sys.stderr, flush=True)
        else:
            failed[job.embodiment] = err
            print(f"[demo] no video for {job.embodiment}: {err}", file=sys.stderr, flush=True)
    return {"files": files, "errors": failed, "episode": episode, "seconds": cfg.video_seconds}


def run_demo(out: str | Path, cfg: DemoConfig = DemoConfig(), stream: Any = None) -> Path:
    """Run every stage into ``out`` (which must be new or empty); returns the path of ``report.html``."""
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: the GL back end is chosen then
    from autoop.demo_report import write_reports

    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise AutoOpError(f"{out} is not empty; give a new --out (a demo never overwrites a previous one)")
    out.mkdir(parents=True, exist_ok=True)
    stages = Stages(stream or sys.stderr, total=5 if cfg.video_seconds > 0 else 4)  # + the report
    t0 = time.perf_counter()
    checkpoint = _checkpoint(cfg)
    from autoop.eval.evaluate import usable_embodiments

    names, skipped = usable_embodiments(cfg.embodiments)
    for name, why in skipped.items():
        print(f"[demo] skipping embodiment {name}: {why}", file=stages.stream, flush=True)
    if not names:
        raise AutoOpError("no embodiment can be built here: " + "; ".join(f"{k}: {v}" for k, v in skipped.items()))
    if cfg.seed == TRAINING_SEED:
        print(f"[demo] warning: seed {cfg.seed} is the training data's seed; the fresh set may repeat training "
              "episodes", file=stages.stream, flush=True)
    figures = out / "figures"
    doc: dict[str, Any] = {"checkpoint": str(checkpoint), "setup_seconds": round(time.perf_counter() - t0, 1),
                           "embodiments": names, "skipped_embodiments": skipped,
                           "config": {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(cfg).items()}}
    with stages.stage("collect", f"{cfg.minutes_per_mood:g} min per mood of fresh human motions, seed {cfg.seed}"):
        doc["collection"] = collect_stage(out / "data", cfg)
    with stages.stage("evaluate", f"model vs scripted operator on {', '.join(names)}"):
        doc["evaluation"] = eval_stage(out / "data", checkpoint, names, cfg, figures)
    with stages.stage("study", f"simulated mood and operator recognition, {cfg.participants} virtual participants"):
        doc["study"] = study_stage(out / "data", checkpoint, names, cfg, out / "study")
    doc["videos"] = {"files": {}, "errors": {}}
    if cfg.video_seconds > 0:
        with stages.stage("video", f"{cfg.video_seconds:g} s of the model per embodiment"):
            doc["videos"] = video_stage(out / "data", checkpoint, names, cfg, out / "videos")
    doc["stage_seconds"] = dict(stages.seconds)
    doc["total_seconds"] = round(time.perf_counter() - t0, 1)
    t1 = time.perf_counter()
    print(f"[demo {stages.total}/{stages.total}] report: demo.json, report.md, report.html", file=stages.stream,
          flush=True)
    (out / "demo.json").write_text(json.dumps(doc, indent=2))
    html = write_reports(doc, out)
    print(f"[demo] report written in {time.perf_counter() - t1:.1f} s", file=stages.stream, flush=True)
    return html
