"""Closed-loop collection of simulated operator sessions in MuJoCo, written as an AutoOp dataset.

Each episode: a simulated participant (:mod:`autoop.hri.human`) moves in the capture volume, the scripted
operator of one mood (:mod:`autoop.hri.operator`) sees the person in the robot-heading frame and drives the
robot (an embodiment, ``bdx`` by default) through its adapter; robot poses come from the simulation, as
mocap would give them. Recorded: the operator's commands (what it pressed, before the robot's safety layer),
the person's head pose (the last tracked one while outside the volume, flagged), the robot's root pose.

Jobs are planned from the minutes per mood and the seed alone, so a collection is reproducible and
resumable: finished episodes are written one by one, and a rerun skips the jobs already in the dataset.
The 75/25 train/test split is by episode, drawn per mood from the seed, and stored with each episode
(``meta.extra["split"]``). A fall ends its episode; see :data:`FALL_MARGIN`.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autoop.data.episode import Episode, EpisodeMeta
from autoop.data.store import Dataset, DatasetWriter
from autoop.errors import AutoOpError
from autoop.hri.human import Participant, SimulatedHuman, sample_participants
from autoop.hri.operator import ScriptedOperator
from autoop.hri.population import (
    SCRIPTED,
    PopulationOperator,
    check_operators,
    episode_operator,
    operator_name,
)
from autoop.hri.scenarios import TRAINING, scenario
from autoop.scale import PROCESS, Backend, check, imap_unordered, in_order
from interface import MOODS, CommandBatch, quat_from_yaw, to_heading_frame
from interface.timing import DT

#: Seconds cut before a fall: the robot tipping over is not something the operator commanded, the
#: seconds before it are ordinary driving and are kept (the episode's meta says it ended in a fall).
FALL_MARGIN = 1.0


#: Shortest episode (s); a top-up shortfall below this is left.
MIN_EPISODE_SECONDS: float = 5.0


@dataclass(frozen=True)
class CollectConfig:
    """What to collect.

    Attributes:
        minutes: mood -> minutes of data.
        seed: seeds everything (jobs, participants, splits).
        episode_seconds: length of one episode (the last of a mood may be shorter).
        embodiment: robot to record on.
        participants: number of distinct simulated participants.
        test_fraction: share of each mood's episodes in the test split.
        top_up_rounds: rounds of replacement episodes after the planned ones: a round plans, per mood and
            split, new episodes (new seeds) for the seconds that falls cut short, until the minutes are
            reached or the rounds are spent. 0 collects only the planned episodes.
        scenario: the kind of simulated people (:data:`autoop.hri.scenarios.SCENARIOS`); ``training`` is
            the default people.
        operators: who drives: ``scripted`` (default: one scripted operator per mood) or an operator
            population of :data:`autoop.hri.population.POPULATIONS` (``multimodal``: named operators whose
            reactions differ for the same situation, one drawn per episode; docs/hri-data.md).
    """

    minutes: Mapping[str, float]
    seed: int = 0
    episode_seconds: float = 60.0
    embodiment: str = "bdx"
    participants: int = 6
    test_fraction: float = 0.25
    top_up_rounds: int = 3
    scenario: str = TRAINING
    operators: str = SCRIPTED

    def __post_init__(self) -> None:
        import embodiments

        scenario(self.scenario)  # an unknown name is refused here
        check_operators(self.operators)
        embodiments.get(self.embodiment)  # and an unknown robot, before any folder is made (issue 21)
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise AutoOpError(f"seed must be a non-negative integer, got {self.seed!r}")
        if isinstance(self.participants, bool) or not isinstance(self.participants, int) or self.participants < 1:
            raise AutoOpError(f"participants must be a positive integer, got {self.participants!r}")
        if not (0.0 <= self.test_fraction < 1.0):
            raise AutoOpError(f"test_fraction must lie in [0, 1), got {self.test_fraction!r}")
        for mood, m in self.minutes.items():
            if mood not in MOODS:
                raise AutoOpError(f"unknown mood {mood!r} in --minutes; known: {', '.join(MOODS)}")
            if not (m >= 0 and math.isfinite(m)):
                raise AutoOpError(f"minutes for {mood} must be a non-negative number, got {m!r}")
        if not (math.isfinite(self.episode_seconds) and self.episode_seconds >= MIN_EPISODE_SECONDS):
            raise AutoOpError(f"episode_seconds must be a number of at least {MIN_EPISODE_SECONDS:g} s, got "
                              f"{self.episode_seconds!r}")
        if self.top_up_rounds < 0:
            raise AutoOpError("top_up_rounds must be >= 0")

    def fingerprint(self) -> str:
        doc = {**asdict(self), "minutes": dict(sorted(self.minutes.items()))}
        if self.scenario == TRAINING:
            del doc["scenario"]  # collections made before scenarios existed keep their fingerprint
        if self.operators == SCRIPTED:
            del doc["operators"]  # and those made before operator populations existed
        doc = json.dumps(doc, sort_keys=True)
        return hashlib.sha256(doc.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Job:
    index: int
    mood: str
    seed: int
    seconds: float
    participant: Participant
    split: str
    top_up: int = 0


def parse_minutes(text: str) -> dict[str, float]:
    """``default=8,angry=6`` -> {"default": 8.0, "angry": 6.0}."""
    out: dict[str, float] = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        if "=" not in part:
            raise AutoOpError(f"--minutes: expected mood=minutes, got {part!r}")
        mood, value = part.split("=", 1)
        if mood.strip() in out:  # it kept the last (issue 21)
            raise AutoOpError(f"--minutes: {mood.strip()} given twice")
        try:
            out[mood.strip()] = float(value)
        except ValueError:
            raise AutoOpError(f"--minutes: {value!r} for {mood} is not a number") from None
    return out


def plan_jobs(cfg: CollectConfig) -> list[Job]:
    """Every episode of the collection, deterministic in the config."""
    people = sample_participants(cfg.participants, cfg.seed, scenario(cfg.scenario).ranges)
    root = np.random.SeedSequence(cfg.seed)
    jobs: list[Job] = []
    for m_index, mood in enumerate(MOODS):
        total = cfg.minutes.get(mood, 0.0) * 60.0
        if total <= 0:
            continue
        n = max(1, math.ceil(total / cfg.episode_seconds - 1e-9))
        lengths = [cfg.episode_seconds] * (n - 1) + [total - cfg.episode_seconds * (n - 1)]
        rng = np.random.default_rng(root.spawn(len(MOODS))[m_index].generate_state(2))
        n_test = int(math.floor(cfg.test_fraction * n + 0.5)) if n > 1 else 0
        n_test = max(n_test, 1) if n > 1 and cfg.test_fraction > 0 else n_test
        test = set(rng.permutation(n)[:n_test].tolist())
        seeds = rng.integers(0, 2**31 - 1, size=n)
        for k in range(n):
            jobs.append(Job(len(jobs), mood, int(seeds[k]), float(lengths[k]),
                            people[int(rng.integers(len(people)))], "test" if k in test else "train"))
    return jobs


@dataclass(frozen=True)
class Kept:
    """What a finished job left in the dataset: its mood, split and kept seconds."""

    mood: str
    split: str
    seconds: float
    top_up: int = 0


def plan_top_up(cfg: CollectConfig, round_: int, first_index: int, kept: Mapping[int, Kept]) -> list[Job]:
    """Replacement episodes of top-up round ``round_`` (>= 1), numbered from ``first_index``.

    Per mood and split, the seconds planned minus the seconds kept so far (falls cut episodes short) are
    collected again in new episodes of at most ``episode_seconds`` (at least :data:`MIN_EPISODE_SECONDS`)
    with fresh seeds, so each split keeps its share of the minutes. Deterministic in the config, the round
    and what was kept.
    """
    planned: dict[tuple[str, str], float] = {}
    for j in plan_jobs(cfg):
        planned[(j.mood, j.split)] = planned.get((j.mood, j.split), 0.0) + j.seconds
    have: dict[tuple[str, str], float] = {}
    for k in kept.values():
        have[(k.mood, k.split)] = have.get((k.mood, k.split), 0.0) + k.seconds
    people = sample_participants(cfg.participants, cfg.seed, scenario(cfg.scenario).ranges)
    rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, 7919, round_]))
    jobs: list[Job] = []
    for mood in MOODS:
        for split in ("train", "test"):
            missing = planned.get((mood, split), 0.0) - have.get((mood, split), 0.0)
            while missing >= MIN_EPISODE_SECONDS - 1e-9:
                seconds = float(min(cfg.episode_seconds, missing))
                jobs.append(Job(first_index + len(jobs), mood, int(rng.integers(0, 2**31 - 1)), seconds,
                                people[int(rng.integers(len(people)))], split, round_))
                missing -= seconds
    return jobs


@dataclass(frozen=True)
class EpisodeResult:
    job: int
    episode: Episode
    fell: bool
    fall_time: float | None


@dataclass
class EpisodeStart:
    """An episode's first state: the robot (the caller closes it), its first observation, the capture
    volume, the person and their first head pose, the operator of the mood, and the episode's generator."""

    robot: Any
    obs: Any
    volume: Any
    human: SimulatedHuman
    head: np.ndarray
    operator: ScriptedOperator
    rng: np.random.Generator


def start_episode(job: Job, embodiment: str, scenario_name: str = TRAINING, operators: str = SCRIPTED) -> EpisodeStart:
    """The robot at the origin at a random heading, the person placed, the operator of the job's mood:
    every draw from the job's seed, in the order every collection has made them (a DAgger round starts
    its episodes the same way). With an operator population (``operators``), the operator is one of its
    profiles, drawn with its style and decisions from the population's own generator
    (:func:`autoop.hri.population.decision_rng`); the episode generator makes the same draws as for the
    scripted operator."""
    import embodiments

    rng = np.random.default_rng(job.seed)
    robot = embodiments.make(embodiment)
    try:
        start_yaw = float(rng.uniform(-np.pi, np.pi))
        obs = robot.reset(job.seed, root_pose=np.concatenate([[0.0, 0.0, 0.0], quat_from_yaw(start_yaw)]))
        volume = robot.scene_config.capture_volume
        human = SimulatedHuman(job.participant, volume, rng, scenario(scenario_name).habits)
        head = human.reset()
        robot.set_human(head)
        operator = episode_operator(operators, job.mood, robot.capabilities(), rng, job.seed)
    except BaseException:
        robot.close()
        raise
    return EpisodeStart(robot, obs, volume, human, head, operator, rng)


def run_job(job: Job, cfg: CollectConfig) -> EpisodeResult:
    """One closed-loop episode in MuJoCo."""
    start = start_episode(job, cfg.embodiment, cfg.scenario, cfg.operators)
    robot, obs, volume, human, head, operator = (start.robot, start.obs, start.volume, start.human, start.head,
                                                 start.operator)
    try:
        n = int(round(job.seconds / DT))
        frames, human_poses, robot_poses, tracked = [], [], [], []
        last_tracked = head.copy()
        fell, fall_time = False, None
        for k in range(n):
            t = k * DT
            inside = volume.contains(head[:2])
            if inside:
                last_tracked = head.copy()
            local = to_heading_frame(head, obs.root_pose) if inside else None
            frame = operator.act(t, local, obs.velocity, obs.mode)
            frames.append(frame)
            human_poses.append(last_tracked)
            robot_poses.append(obs.root_pose.copy())
            tracked.append(inside)
            robot.apply(frame)
            obs = robot.step()
            head = human.step(DT, obs.root_pose)
            robot.set_human(head)
            if obs.fallen:
                fell, fall_time = True, (k + 1) * DT
                break
    finally:
        robot.close()
    keep = len(frames)
    if fell:
        keep = max(1, keep - int(round(FALL_MARGIN / DT)))
    commands = CommandBatch.from_frames(frames[:keep])
    population = {}
    if isinstance(operator, PopulationOperator):
        # only for a population: a default collection's episodes are as before
        population = {"operators": cfg.operators, "operator_style": asdict(operator.style),
                      "decisions": [d.as_dict() for d in operator.decisions if d.t < keep * DT]}
    meta = EpisodeMeta(
        mood=job.mood, embodiment=cfg.embodiment,
        operator=operator_name(operator),
        participant=job.participant.id,
        source="sim", seed=job.seed,
        extra={"job": job.index, "split": job.split, "fell": fell, "fall_time": fall_time,
               "collection": cfg.fingerprint(), "participant_style": asdict(job.participant),
               "planned_seconds": job.seconds, "top_up": job.top_up,
               # only for held-out people: a default collection's episodes (and fingerprint) are as before
               **({} if cfg.scenario == TRAINING else {"scenario": cfg.scenario}), **population},
    )
    episode = Episode(meta, np.array(human_poses[:keep]), np.array(robot_poses[:keep]),
                      np.array(tracked[:keep], dtype=bool), commands)
    return EpisodeResult(job.index, episode, fell, fall_time)


def _run(args: tuple[Job, CollectConfig]) -> EpisodeResult:
    return run_job(*args)


@dataclass
class CollectReport:
    dataset: str
    planned: int
    already_done: int
    collected: int
    falls: list[dict] = field(default_factory=list)
    seconds_per_mood: dict[str, float] = field(default_factory=dict)
    top_up_episodes: int = 0
    #: mood -> seconds of the planned minutes still missing after the last top-up round (falls).
    short_seconds: dict[str, float] = field(default_factory=dict)


def collect(out: str | Path, cfg: CollectConfig, workers: int | None = None,
            progress: Callable[[Iterable[EpisodeResult], int], Iterable[EpisodeResult]] | None = None,
            backend: Backend | None = None) -> CollectReport:
    """Collect every planned episode not yet in ``out``, then the top-up rounds; finished episodes are
    written as they complete, so an interrupted collection resumes where it stopped (rerun the same call).
    The episodes run on ``backend`` (:mod:`autoop.scale`; default the process pool)."""
    backend = check(backend)
    out = Path(out)
    jobs = plan_jobs(cfg)
    kept: dict[int, Kept] = {}
    if (out / "meta" / "info.json").exists():
        ds = Dataset.open(out)
        for e in ds.episodes:
            if "collection" not in e.meta.extra and e.meta.source != "sim":
                # an imported log (`autoop data import`, source "csv:..."): part of no collection, so it does
                # not lock the dataset out of the collection it was added to (issue 21)
                continue
            # an episode in quarantine still counts as done: its job, rerun, would give the same episode
            if e.meta.extra.get("collection") != cfg.fingerprint():
                raise AutoOpError(f"{out} holds episodes of another collection (other minutes, seed or settings); "
                                  "collect into a new directory or repeat the same command to resume")
            kept[int(e.meta.extra["job"])] = Kept(e.meta.mood, str(e.meta.extra["split"]), e.duration,
                                                  int(e.meta.extra.get("top_up", 0)))
    report = CollectReport(str(out), len(jobs), sum(1 for j in jobs if j.index in kept), 0)
    next_index = len(jobs)
    with DatasetWriter(out, robot_type=cfg.embodiment) as writer:
        for round_ in range(cfg.top_up_rounds + 1):
            if round_ > 0:
                # planned from the rounds before only, so a resumed round plans the same jobs
                before = {i: k for i, k in kept.items() if k.top_up < round_}
                jobs = plan_top_up(cfg, round_, next_index, before)
                if not jobs:
                    break
                next_index += len(jobs)
                report.planned += len(jobs)
                report.already_done += sum(1 for j in jobs if j.index in kept)
            todo = [j for j in jobs if j.index not in kept]
            for r in _run_jobs(todo, cfg, workers, progress, backend):
                writer.add(r.episode)
                writer.flush()  # one episode at a time: an interrupt loses only the episodes not yet written
                meta = r.episode.meta
                kept[r.job] = Kept(meta.mood, str(meta.extra["split"]), r.episode.duration, round_)
                report.collected += 1
                report.top_up_episodes += int(round_ > 0)
                report.seconds_per_mood[meta.mood] = report.seconds_per_mood.get(meta.mood, 0.0) + r.episode.duration
                if r.fell:
                    report.falls.append({"job": r.job, "mood": meta.mood, "fall_time": r.fall_time})
    planned: dict[str, float] = {}
    for j in plan_jobs(cfg):
        planned[j.mood] = planned.get(j.mood, 0.0) + j.seconds
    for mood, seconds in planned.items():
        short = seconds - sum(k.seconds for k in kept.values() if k.mood == mood)
        if short > 1e-6:
            report.short_seconds[mood] = short
    return report


def _run_jobs(todo: list[Job], cfg: CollectConfig, workers: int | None,
              progress: Callable[[Iterable[EpisodeResult], int], Iterable[EpisodeResult]] | None,
              backend: Backend = PROCESS) -> Iterator[EpisodeResult]:
    """Run ``todo`` (in parallel when ``workers`` > 1, or as Ray tasks), yielding the results in ``todo``'s
    order, each as soon as those before it are done: the dataset's episode order (and so every training
    run's batches) is the plan's, whichever worker finishes first. A result finished ahead of an earlier
    one is held until that one is written; an interrupt loses both, and resuming runs them again."""
    if not todo:
        return
    pool = None
    if backend.kind == "process" and max(1, min(workers or os.cpu_count() or 1, len(todo))) == 1:
        results: Iterable[EpisodeResult] = (run_job(j, cfg) for j in todo)
    else:
        pool = imap_unordered(_run, [(j, cfg) for j in todo], workers, backend)
        results = pool
    try:
        yield from in_order(progress(results, len(todo)) if progress else results, [j.index for j in todo],
                            key=lambda r: r.job)
    finally:
        if pool is not None:
            pool.close()
