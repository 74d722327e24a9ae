"""Pilot a study in simulation (``autoop study simulate``): the protocol's trials as closed-loop rollouts,
answered by scripted observers.

It lives in :mod:`autoop.eval` (it runs the evaluation's rollouts) and uses :mod:`studies` for the
protocol, schedule, sheets and observers; ``studies/`` itself never imports ``autoop``.

* Mood recognition: a :class:`~studies.observers.MoodObserver` is trained on the scripted operator's
  labelled recordings (train split, windows as long as a trial), then shown the model's rollouts of each
  mood on each embodiment; its answers fill the response sheet.
* Operator recognition: the scripted operator and the model drive the robot on the same replayed human
  motions; a classifier two-sample test (:func:`~studies.observers.two_sample`) is trained on windows of
  both and tested on windows of held-out human motions. Each trial's answer is its windows' mean held-out
  probability (> 0.5: "model").

Virtual participant ``i`` sees, for a condition, episode ``i mod E`` of that condition's episodes with
seed ``i * repeats + r`` for its ``r``-th showing, so no rollout answers two trials and every participant
meets its own scripted-operator style (the scripted operator draws its style from the seed; seeds shared
by all participants would give the discriminator a few styles to learn rather than "the operator"). The result is an
ordinary study directory per embodiment, which ``autoop study analyze`` and ``report`` read as any other.
"""

from __future__ import annotations

import re
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autoop.data.store import Dataset
from autoop.eval.evaluate import SCRIPTED, EvalJob, run_jobs, select_episodes
from autoop.runtime import RuntimeConfig
from autoop.scale import Backend, check
from studies import stats
from studies.errors import StudyError
from studies.features import Motion, from_episode, from_rollout, windows
from studies.observers import MoodObserver, ObserverConfig, train_mood_observer, two_sample
from studies.protocol import MOOD_RECOGNITION, OPERATOR_RECOGNITION, Protocol, load_protocol, parse_protocol
from studies.schedule import Schedule, Trial, make_schedule
from studies.sheets import SCHEDULE, Response, append_responses, now, write_study


@dataclass(frozen=True)
class SimulationConfig:
    """``seconds`` replaces every block's trial length; ``episodes`` caps the replayed human motions per
    condition (E above; None: every episode of the split); ``window_seconds``: discriminator windows."""

    checkpoint: str
    data: str
    embodiments: tuple[str, ...] = ("bdx",)
    protocol: str = "paper"
    participants: int = 8
    seconds: float = 20.0
    episodes: int | None = None
    window_seconds: float = 10.0
    mood_split: str = "test"
    operator_split: str = "all"
    seed: int = 0
    workers: int | None = None
    observer: ObserverConfig = field(default_factory=ObserverConfig)


def with_trial_seconds(protocol: Protocol, seconds: float) -> Protocol:
    """The protocol with every ``trial_seconds`` set to ``seconds`` (text rewritten and parsed again)."""
    text = re.sub(r"(?m)^(\s*trial_seconds\s*=\s*)[-+0-9.eE]+", lambda m: f"{m.group(1)}{seconds:g}", protocol.text)
    text = f"# Simulated study: trial_seconds set to {seconds:g} s by `autoop study simulate`.\n" + text
    return parse_protocol(text, "<simulated protocol>")


def train_observer(dataset: Dataset, moods: tuple[str, ...], seconds: float, cfg: ObserverConfig) -> MoodObserver:
    """The mood observer, on windows of the scripted operator's train-split recordings of ``moods``."""
    motions: list[Motion] = []
    labels: list[str] = []
    groups: list[int] = []
    chosen = select_episodes(dataset, "train", moods)
    for i in chosen:
        mood = dataset.episodes[i].meta.mood
        ws = windows(from_episode(dataset.episode(i)), seconds, seconds / 4)
        motions += ws
        labels += [mood] * len(ws)
        groups += [i] * len(ws)
    return train_mood_observer(motions, labels, groups, cfg)


@dataclass(frozen=True)
class Assignment:
    """Which rollout answers a scheduled trial."""

    trial: Trial
    policy: str
    episode: int
    seed: int


#: Grouped cross-validation (the observers') needs at least this many groups (recordings) per class.
MIN_GROUPS = 2


def assign(dataset: Dataset, protocol: Protocol, schedule: Schedule, cfg: SimulationConfig) -> list[Assignment]:
    out = []
    for block in protocol.blocks:
        if block.kind == MOOD_RECOGNITION:
            pools = {c: select_episodes(dataset, cfg.mood_split, [c])[:cfg.episodes] for c in block.conditions}
        else:
            mood = block.mood or "default"
            pool = select_episodes(dataset, cfg.operator_split, [mood])[:cfg.episodes]
            if len(pool) < MIN_GROUPS:
                capped = f" (--episodes {cfg.episodes} caps it)" if cfg.episodes is not None else ""
                raise StudyError(dataset.root, f"block {block.id!r}: the operator discriminator holds each replayed "
                                               f"human motion out as a whole, so it needs at least {MIN_GROUPS} "
                                               f"episodes of mood {mood!r} in the {cfg.operator_split!r} split; it "
                                               f"has {len(pool)}{capped}", field="episodes")
            pools = dict.fromkeys(block.conditions, pool)
        for i, pid in enumerate(schedule.participants):
            seen: dict[str, int] = {}
            for t in schedule.of(pid, block.id):
                eps = pools[t.condition]
                r = seen.get(t.condition, 0)
                seen[t.condition] = r + 1
                policy = SCRIPTED if t.condition == "operator" else cfg.checkpoint
                out.append(Assignment(t, policy, eps[i % len(eps)], i * block.repeats + r))
    return out


def _motion(rollouts: dict, a: Assignment, visible: np.ndarray | None) -> Motion:
    return from_rollout(rollouts[(a.policy, a.episode, a.seed)], visible)


def _windows(m: Motion, seconds: float) -> list[Motion]:
    ws = windows(m, seconds)
    return ws or ([m] if len(m) >= 2 else [])


def answer(protocol: Protocol, assignments: list[Assignment], rollouts: dict, observer: MoodObserver,
           cfg: SimulationConfig, visible: np.ndarray | None = None) -> tuple[list[Response], dict]:
    """Responses for every assignment, and what the observers measured; ``visible`` (``(10,)`` bool): the
    channels the robot executes, the others read as neutral by the observers (:func:`from_rollout`)."""
    stamp = now()
    responses: list[Response] = []
    measured: dict[str, Any] = {}
    for block in protocol.blocks:
        mine = [a for a in assignments if a.trial.block == block.id]
        if block.kind == MOOD_RECOGNITION:
            preds = observer.predict([_motion(rollouts, a, visible) for a in mine])
            for a, p in zip(mine, preds):
                label = p if p in block.labels else block.labels[0]
                responses.append(Response(a.trial.participant, block.id, a.trial.trial, a.trial.condition, label,
                                          stamp, "sim:mood-observer"))
            continue
        keys = sorted({(a.policy, a.episode, a.seed) for a in mine}, key=str)
        wins = {k: _windows(from_rollout(rollouts[k], visible), cfg.window_seconds) for k in keys}
        a_keys = [k for k in keys if k[0] == SCRIPTED]
        b_keys = [k for k in keys if k[0] != SCRIPTED]
        test = two_sample([w for k in a_keys for w in wins[k]], [w for k in b_keys for w in wins[k]],
                          [k[1] for k in a_keys for _ in wins[k]], [k[1] for k in b_keys for _ in wins[k]],
                          cfg.observer)
        owner = [k for k in a_keys for _ in wins[k]] + [k for k in b_keys for _ in wins[k]]
        prob = {k: float(np.mean([p for o, p in zip(owner, test.prob_b) if o == k])) for k in keys}
        for a in mine:
            label = "model" if prob[(a.policy, a.episode, a.seed)] > 0.5 else "operator"
            responses.append(Response(a.trial.participant, block.id, a.trial.trial, a.trial.condition, label,
                                      stamp, "sim:discriminator"))
        _, correct, total = test.by_group()
        measured[block.id] = {
            "discriminator": "classifier two-sample test: standardized logistic regression on the "
                             f"'{cfg.observer.features}' features, windows of {cfg.window_seconds:g} s, held out by "
                             "replayed human motion",
            "windows": test.n,
            "top_cues": [list(c) for c in test.cues],
            "accuracy": stats.proportion(test.correct, test.n, 0.5).to_dict(),
            "equivalence": stats.tost_binomial(test.correct, test.n, block.equivalence_margin).to_dict(),
            "bootstrap_ci_by_episode": list(stats.cluster_bootstrap(correct, total, cfg.seed)),
        }
    return responses, measured


def visible_channels(embodiment: str) -> np.ndarray:
    """``(10,)`` bool: the channels ``embodiment`` executes (its capabilities)."""
    import embodiments

    robot = embodiments.make(embodiment)
    try:
        return np.array([c.supported for c in robot.capabilities().channels], dtype=bool)
    finally:
        robot.close()


def simulate(cfg: SimulationConfig, out: str | Path,
             progress: Callable[[Iterable[dict], int], Iterable[dict]] | None = None,
             backend: Backend | None = None) -> dict[str, Path]:
    """Run the simulated study on every embodiment (the rollouts on ``backend``, :mod:`autoop.scale`;
    default the process pool); returns the study directory of each."""
    backend = check(backend)
    out = Path(out)
    for emb in cfg.embodiments:
        if (out / emb / SCHEDULE).exists():
            raise StudyError(out / emb, "already holds a study; choose a new --out (nothing is overwritten)")
    protocol = with_trial_seconds(load_protocol(cfg.protocol), cfg.seconds)
    kinds = {b.kind for b in protocol.blocks}
    if not kinds <= {MOOD_RECOGNITION, OPERATOR_RECOGNITION}:
        raise StudyError(cfg.protocol, f"cannot simulate block kinds {sorted(kinds)}")
    dataset = Dataset.open(cfg.data)
    schedule = make_schedule(protocol, cfg.participants, cfg.seed)
    mood_blocks = [b for b in protocol.blocks if b.kind == MOOD_RECOGNITION]
    moods = tuple(dict.fromkeys(c for b in mood_blocks for c in b.conditions))
    assignments = assign(dataset, protocol, schedule, cfg)  # checks the pools before any work
    observer = train_observer(dataset, moods, cfg.seconds, cfg.observer) if moods else None
    dirs = {}
    for emb in cfg.embodiments:
        runtime = RuntimeConfig()
        jobs = sorted({EvalJob(a.policy, emb, a.episode, a.seed, cfg.seconds, runtime, True) for a in assignments},
                      key=lambda j: (j.policy, j.episode, j.seed))
        t1 = time.perf_counter()
        rows = list(run_jobs(cfg.data, jobs, cfg.workers, progress, backend))
        rollouts = {(r["policy"], r["episode"], r["seed"]): r["_rollout"] for r in rows}
        responses, measured = answer(protocol, assignments, rollouts, observer, cfg, visible_channels(emb))
        falls = sum(1 for r in rows if r["fell"])
        sim = {
            "embodiment": emb, "checkpoint": cfg.checkpoint, "data": cfg.data,
            "config": {k: v for k, v in asdict(cfg).items() if k != "embodiments"},
            "rollouts": len(rows), "falls": falls, "rollout_wall_s": round(time.perf_counter() - t1, 1),
            "mood_observer": None if observer is None else {
                "trained_on": "scripted operator's train-split recordings", "windows": observer.windows,
                "labels": list(observer.labels), "cv_accuracy": observer.cv_accuracy,
                "model": f"standardized logistic regression (C={cfg.observer.c})"},
            "operator": measured,
        }
        root = write_study(out / emb, protocol, schedule, extra={"simulation": sim})
        append_responses(root, responses)
        dirs[emb] = root
    return dirs
