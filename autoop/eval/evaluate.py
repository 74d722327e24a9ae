"""Closed-loop evaluation of a checkpoint (and the scripted operator) on recorded test episodes.

For each policy, embodiment, episode of the split and seed, :func:`autoop.eval.rollout` replays the
episode's human motion while the policy drives the robot. Metrics are averaged over the episodes of a mood
(weighted by their length) for each seed, then reported as mean and standard deviation over the seeds, as
the paper's table does (``mean +- std``). Episodes run in parallel processes (or Ray tasks:
:mod:`autoop.scale`), each process loading the checkpoint once; within a process up to ``batch`` rollouts
of one checkpoint run side by side with their model calls batched (:func:`group_jobs`,
:func:`autoop.eval.rollouts_batched`).
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from autoop.data.store import Dataset
from autoop.errors import AutoOpError
from autoop.runtime import RuntimeConfig
from autoop.scale import PROCESS, Backend, imap_unordered
from interface import MOODS

if TYPE_CHECKING:  # the embodiments package loads MuJoCo and every robot: imported where robots are made
    from embodiments.contract import Embodiment

#: Metrics averaged per mood, in report order.
METRICS: tuple[str, ...] = (
    "fae_deg", "te_m", "msd", "fell", "behaviors_per_min", "mode_switches_per_min", "walk_fraction",
    "closest_m", "untracked_fraction", "policy_ms_per_tick", "real_time_factor",
)
SCRIPTED: str = "scripted"


def usable_embodiments(wanted: tuple[str, ...] | None = None) -> tuple[list[str], dict[str, str]]:
    """Of ``wanted`` (None: every registered embodiment), those that can be built here, and ``{name: why
    not}`` for the others (missing robot data or policy weights)."""
    import embodiments

    known = embodiments.names()
    for name in wanted or ():
        if name not in known:
            raise AutoOpError(f"unknown embodiment {name!r}; registered: {', '.join(known)}")
    ok, skipped = [], {}
    for name in wanted or known:
        try:
            embodiments.make(name).close()
        except (FileNotFoundError, ImportError, OSError) as e:
            skipped[name] = str(e)
        else:
            ok.append(name)
    return ok, skipped


@dataclass(frozen=True)
class EvalJob:
    """One rollout: ``policy`` is a checkpoint directory or :data:`SCRIPTED`; ``operators`` picks which
    operators :data:`SCRIPTED` stands for (``"scripted"``, or a population of :mod:`autoop.hri.population`)."""

    policy: str
    embodiment: str
    episode: int
    seed: int
    seconds: float | None
    runtime: RuntimeConfig
    keep_rollout: bool = False
    operators: str = "scripted"


@dataclass
class EvalReport:
    """Per (policy, embodiment, mood): ``{metric: [mean, std]}`` over seeds, plus the raw per-rollout rows."""

    rows: list[dict[str, Any]] = field(default_factory=list)
    summary: dict[str, dict[str, dict[str, dict[str, list[float]]]]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the summary and the per-rollout metric rows (without the trajectories)."""
        return {"summary": self.summary, "rollouts": [{k: v for k, v in r.items() if k != "_rollout"} for r in self.rows]}

    def rollouts(self) -> list[Any]:
        """The :class:`~autoop.eval.Rollout` objects kept (``keep_rollouts`` in :func:`evaluate`)."""
        return [r["_rollout"] for r in self.rows if r.get("_rollout") is not None]


def select_episodes(dataset: Dataset, split: str, moods: Sequence[str]) -> list[int]:
    """Indices of the episodes of ``split`` (``"all"``: every one) whose mood is in ``moods``; episodes in
    quarantine are left out."""
    for m in moods:
        if m not in MOODS:
            raise AutoOpError(f"unknown mood {m!r}; known: {', '.join(MOODS)}")
    out = []
    for i in dataset.usable:
        e = dataset.episodes[i]
        s = e.meta.extra.get("split", "train")
        if (split == "all" or s == split) and e.meta.mood in moods:
            out.append(i)
    if not out:
        raise AutoOpError(no_episodes_message(dataset, split, moods))
    return out


def split_counts(dataset: Dataset) -> dict[str, dict[str, int]]:
    """``{split: {mood: episodes}}`` of the usable episodes (an episode without a recorded split is train)."""
    counts: dict[str, dict[str, int]] = {}
    for i in dataset.usable:
        e = dataset.episodes[i]
        per = counts.setdefault(str(e.meta.extra.get("split", "train")), {})
        per[e.meta.mood] = per.get(e.meta.mood, 0) + 1
    return counts


def no_episodes_message(dataset: Dataset, split: str, moods: Sequence[str]) -> str:
    """Why :func:`select_episodes` found nothing: the episodes the dataset has, by split and mood, and how to
    reach them (imported episodes count as train unless imported with ``--split test``)."""
    counts = split_counts(dataset)
    head = f"{dataset.root}: no {split} episodes of mood {', '.join(moods)}"
    if not counts:
        return head + " (it has no usable episode)"
    has = "; ".join(f"{sum(per.values())} {s} episode(s) ({', '.join(f'{m} {n}' for m, n in sorted(per.items()))})"
                    for s, per in sorted(counts.items()))
    hints = []
    others = [s for s, per in sorted(counts.items()) if s != split and any(m in per for m in moods)]
    if split != "all" and others:
        hints.append(" or ".join(f"--split {s}" for s in [*others, "all"]))
    here = {m for s, per in counts.items() if split in ("all", s) for m in per}
    if here and not here & set(moods):
        hints.append(" or ".join(f"--mood {m}" for m in sorted(here)))
    if not hints:  # neither the split nor the mood alone: name a pair that has episodes
        s, per = min(counts.items())
        hints.append(f"--split {s} --mood {min(per)}")
    tip = "imported episodes count as train unless imported with --split test"
    return f"{head} (it has {has}: {tip}" + (f"; give {', or '.join(hints)}" if hints else "") + ")"


def plan_eval(dataset: Dataset, policies: Sequence[str], embodiments: Sequence[str], split: str,
              moods: Sequence[str], seeds: int, seconds: float | None = None,
              runtime: RuntimeConfig | None = None, keep_rollouts: bool = False,
              operators: str = "scripted") -> list[EvalJob]:
    """Every rollout of an evaluation, deterministic in its arguments (seeds are 0..seeds-1); with
    ``keep_rollouts`` the seed-0 rollouts return their trajectories; ``operators``: who :data:`SCRIPTED`
    stands for (:class:`EvalJob`)."""
    from autoop.hri.population import check_operators

    check_operators(operators)
    runtime = runtime or RuntimeConfig()
    if seeds < 1:
        raise AutoOpError("--seeds must be at least 1")
    episodes = select_episodes(dataset, split, moods)
    return [EvalJob(p, e, i, s, seconds, runtime, keep_rollouts and s == 0, operators) for p in policies
            for e in embodiments for i in episodes for s in range(seeds)]


#: Most rollouts run side by side in a worker, their plans batched (``--batch``).
DEFAULT_BATCH: int = 8


def group_jobs(jobs: Sequence[EvalJob], batch: int = DEFAULT_BATCH) -> list[tuple[EvalJob, ...]]:
    """The jobs in the groups a worker runs side by side (:func:`autoop.eval.rollouts_batched`): the seeds
    of one episode for one checkpoint, embodiment and (synchronous) runtime, in plan order (alike lengths:
    they finish together), cut into the fewest runs of at most ``batch`` of alike size; scripted and
    asynchronous jobs alone. Depends only on the jobs and ``batch``, not on the workers, so an evaluation
    gives the same numbers on any number of cores (for a given ``batch``)."""
    if batch < 1:
        raise AutoOpError(f"--batch must be at least 1, got {batch}")
    groups: list[tuple[EvalJob, ...]] = []
    pending: dict[tuple, list[EvalJob]] = {}
    for job in jobs:
        if batch == 1 or job.policy == SCRIPTED or job.runtime.asynchronous:
            groups.append((job,))
        else:
            pending.setdefault((job.policy, job.embodiment, job.runtime, job.episode), []).append(job)
    for same in pending.values():
        n = -(-len(same) // batch)  # groups
        bounds = np.linspace(0, len(same), n + 1).round().astype(int)
        groups.extend(tuple(same[a:b]) for a, b in itertools.pairwise(bounds))
    return groups


class _Worker:
    """Per-process cache of the dataset, the robots and the loaded checkpoints; relative checkpoint paths
    are taken from ``cwd`` where given (the caller's directory, for workers that run elsewhere)."""

    def __init__(self, data: str, cwd: str | None = None) -> None:
        self.dataset = Dataset.open(data)
        self.cwd = cwd
        self.robots: dict[str, list[Embodiment]] = {}
        self.models: dict[str, Any] = {}

    def _robots(self, name: str, n: int) -> list[Embodiment]:
        import embodiments

        have = self.robots.setdefault(name, [])
        while len(have) < n:
            have.append(embodiments.make(name))
        return have[:n]

    def _policy(self, job: EvalJob) -> Any:
        from autoop.eval.rollout import ModelPolicy, ScriptedPolicy

        if job.policy == SCRIPTED:
            return ScriptedPolicy(job.operators)
        if job.policy not in self.models:
            from autoop.model import load_checkpoint

            path = job.policy if self.cwd is None else os.path.join(self.cwd, job.policy)
            self.models[job.policy] = load_checkpoint(path)[0]
        return ModelPolicy(self.models[job.policy], job.runtime)

    def run(self, group: Sequence[EvalJob]) -> list[dict[str, Any]]:
        """The rows of a group of jobs (:func:`group_jobs`), run side by side on robots of their own."""
        from autoop.eval.rollout import rollouts_batched

        if len({j.embodiment for j in group}) != 1:
            raise ValueError("a group of jobs runs on one embodiment")
        robots = self._robots(group[0].embodiment, len(group))
        episodes = [self.dataset.episode(j.episode) for j in group]
        policies = [self._policy(j) for j in group]
        if len({j.seconds for j in group}) != 1:
            raise ValueError("a group of jobs shares one rollout length")
        results = rollouts_batched(robots, episodes, policies, [j.seed for j in group], group[0].seconds)
        return [{"policy": j.policy, "embodiment": j.embodiment, "episode": j.episode, "seed": j.seed,
                 "mood": e.meta.mood, "seconds": r.seconds, "fall_time": r.fall_time, **r.metrics(),
                 "runtime_stats": r.policy_stats, "_rollout": r if j.keep_rollout else None}
                for j, e, r in zip(group, episodes, results)]


_WORKER: _Worker | None = None


def _init(data: str, threads: int, cwd: str | None = None) -> None:
    global _WORKER  # noqa: PLW0603 - one per worker process: the process is the cache's owner
    import torch

    torch.set_num_threads(threads)
    _WORKER = _Worker(data, cwd)


def _run(group: tuple[EvalJob, ...]) -> list[dict[str, Any]]:
    assert _WORKER is not None
    return _WORKER.run(group)


def run_jobs(data: str | Path, jobs: Sequence[EvalJob], workers: int | None = None,
             progress: Callable[[Iterable[dict], int], Iterable[dict]] | None = None,
             backend: Backend | None = None, batch: int = DEFAULT_BATCH) -> Iterator[dict[str, Any]]:
    """Run ``jobs`` on ``backend`` (default: in parallel processes when ``workers`` > 1, else in this
    process; ``Backend("ray")``: Ray tasks, see :mod:`autoop.scale`), in the groups of :func:`group_jobs`
    (``batch`` 1: each rollout alone); yields rows as they finish."""
    backend = backend or PROCESS
    groups = group_jobs(jobs, batch)
    if backend.kind == "process" and max(1, min(workers or os.cpu_count() or 1, len(groups))) == 1:
        import torch

        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # as in the worker processes: small models run fastest on one thread
        try:
            worker = _Worker(str(data))
            results: Iterable[dict] = (row for g in groups for row in worker.run(g))
            yield from (progress(results, len(jobs)) if progress else results)
        finally:
            torch.set_num_threads(threads)
        return
    # Ray workers may run on other machines: the dataset by absolute path, checkpoints from this directory
    initargs = (str(data), 1) if backend.kind == "process" else (str(Path(data).resolve()), 1, os.getcwd())
    batches = imap_unordered(_run, groups, workers, backend, initializer=_init, initargs=initargs)
    results = (row for rows in batches for row in rows)
    try:
        yield from (progress(results, len(jobs)) if progress else results)
    finally:
        batches.close()


def summarize(rows: Sequence[dict[str, Any]]) -> dict[str, dict[str, dict[str, dict[str, list[float]]]]]:
    """``summary[policy][embodiment][mood][metric] = [mean, std]`` over seeds of the per-seed,
    length-weighted mean over episodes, except ``fell``: the fraction of rollouts that fell, unweighted (a
    fall ends its rollout, so by length a fallen rollout would all but vanish from it); ``falls`` and
    ``rollouts`` are counts (``[n, 0]``). A fallen rollout's other metrics cover its frames before the fall."""
    out: dict[str, Any] = {}
    keys = sorted({(r["policy"], r["embodiment"], r["mood"]) for r in rows})
    for policy, emb, mood in keys:
        mine = [r for r in rows if (r["policy"], r["embodiment"], r["mood"]) == (policy, emb, mood)]
        per_seed = []
        for seed in sorted({r["seed"] for r in mine}):
            rs = [r for r in mine if r["seed"] == seed]
            w = np.array([max(r["seconds"], 1e-9) for r in rs])
            per_seed.append({m: float(np.average([r[m] for r in rs], weights=None if m == "fell" else w))
                             for m in METRICS})
        stats = {m: [float(np.mean([s[m] for s in per_seed])), float(np.std([s[m] for s in per_seed]))]
                 for m in METRICS}
        stats["rollouts"] = [float(len(mine)), 0.0]
        stats["falls"] = [float(sum(bool(r["fell"]) for r in mine)), 0.0]
        out.setdefault(policy, {}).setdefault(emb, {})[mood] = stats
    return out


def evaluate(data: str | Path, policies: Sequence[str], embodiments: Sequence[str], *, split: str = "test",
             moods: Sequence[str] = ("default",), seeds: int = 3, seconds: float | None = None,
             runtime: RuntimeConfig | None = None, workers: int | None = None,
             progress: Callable[[Iterable[dict], int], Iterable[dict]] | None = None,
             keep_rollouts: bool = False, backend: Backend | None = None,
             batch: int = DEFAULT_BATCH, operators: str = "scripted") -> EvalReport:
    """Plan, run (on ``backend``, default the process pool; ``batch`` rollouts of a checkpoint side by side
    per worker, their model calls batched: :func:`group_jobs`) and summarize an evaluation (see the module
    docstring)."""
    jobs = plan_eval(Dataset.open(data), policies, embodiments, split, moods, seeds, seconds, runtime, keep_rollouts,
                     operators)
    rows = sorted(run_jobs(data, jobs, workers, progress, backend, batch),
                  key=lambda r: (r["policy"], r["embodiment"], r["episode"], r["seed"]))
    return EvalReport(rows, summarize(rows))


def runtime_config(**overrides: Any) -> RuntimeConfig:
    """A :class:`RuntimeConfig` with the given fields changed (None values ignored)."""
    return replace(RuntimeConfig(), **{k: v for k, v in overrides.items() if v is not None})


def transfer_notes(names: list[str]) -> dict[str, list[str]]:
    """Per embodiment, what of the interface does not transfer to it (its capability declarations)."""
    import embodiments as emb_pkg

    notes: dict[str, list[str]] = {}
    for name in names:
        robot = emb_pkg.make(name)
        try:
            caps = robot.capabilities()
        finally:
            robot.close()
        lines = [f"channel {c.channel}: {c.note}" for c in caps.channels if not c.supported]
        lines += [f"behavior {b}: {why}" for b, why in caps.unsupported_behaviors.items()]
        notes[name] = lines
    return notes
