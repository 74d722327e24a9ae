"""Closed-loop data aggregation (DAgger) with a scripted operator as the expert.

A trained model drives the robot in MuJoCo while a simulated person reacts to it (as in a collection,
:mod:`autoop.hri.collect`, but the model, not the operator, is in the loop). Beside it runs a *shadow*
operator of the episode's mood (the scripted one, or one of a population's: ``CollectConfig.operators``):
every tick it perceives what the operator would (the person in the robot-heading frame, the robot's
velocity and mode) and then takes the command the model sent as its own
(:meth:`~autoop.hri.operator.ScriptedOperator.take_over`: its sticks, its mode and the time that mode was
entered, and the cooldown of the behaviors the model fired; its own unexecuted presses leave no trace). Every
``label_every`` frames from frame M on, a copy of the shadow is let loose for N frames on what actually
happened next: its commands are the label of a training window whose inputs are what the model saw (the
M past human frames) and sent (the M past commands). So the labels say what the operator would have
done from the states the *model* visits, starting from the sticks where the model left them.

The windows are saved as one ``.npz`` file (:func:`save_windows`) that training adds to a dataset's
training windows (``TrainConfig.extra_windows``, ``autoop train --extra-windows``). Episodes are planned
like a collection's (moods, minutes, seed; :func:`autoop.hri.collect.plan_jobs`), so a round is
reproducible; it must use seeds of its own (not a training collection's, not the benchmark's).
"""

from __future__ import annotations

import copy
import json
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autoop.atomic import atomic_path
from autoop.digest import file_sha256
from autoop.errors import AutoOpError
from autoop.hri.collect import FALL_MARGIN, CollectConfig, Job, plan_jobs, start_episode
from autoop.hri.operator import ScriptedOperator
from autoop.hri.population import operator_name
from autoop.scale import Backend, imap_unordered, in_order
from interface import MODES, behavior_id, mood_index, to_heading_frame
from interface.timing import DT

WINDOW_FIELDS = ("human", "past", "future", "behavior", "mode", "mood", "episode", "start")


@dataclass(frozen=True)
class DaggerConfig:
    """One round: ``checkpoint`` drives the episodes that ``episodes`` plans (a collection's plan: moods,
    minutes, seed, episode length, robot, people; its split is ignored); a label window every
    ``label_every`` frames; ``runtime``: options of the model's predictor (``discrete`` etc.)."""

    checkpoint: str
    episodes: CollectConfig
    label_every: int = 5
    runtime: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if isinstance(self.label_every, bool) or not isinstance(self.label_every, int) or self.label_every < 1:
            raise AutoOpError(f"label_every: expected a positive number of frames, got {self.label_every!r}")
        from autoop.eval.fidelity_set import reserved_seed

        if (owner := reserved_seed(self.episodes.seed)) is not None:
            raise AutoOpError(f"seed {self.episodes.seed} is the fidelity benchmark's held-out set {owner}; "
                              "choose another")


def _label_windows(human: np.ndarray, past: np.ndarray, starts: list[int], chunks: list[list],
                   m: int, mood: int, episode: int) -> dict[str, np.ndarray]:
    """Windows starting at ``starts``: inputs from the per-frame rows, labels from the shadow copies' N
    frames each (commands; first behavior and majority mode by the training windows' own rule)."""
    from autoop.train.windows import window_labels

    k = np.asarray(starts, dtype=np.int64)
    idx = k[:, None] + np.arange(-m, 0)[None, :]
    behavior, mode = window_labels(
        np.array([[behavior_id(f.behavior) if f.behavior else 0 for f in c] for c in chunks]),
        np.array([[MODES.index(f.mode) for f in c] for c in chunks]))
    return {
        "human": human[idx], "past": past[idx],
        "future": np.stack([np.stack([f.axes for f in c]) for c in chunks]).astype(np.float32),
        "behavior": behavior, "mode": mode,
        "mood": np.full(len(k), mood, dtype=np.int64), "episode": np.full(len(k), episode, dtype=np.int64),
        "start": k,
    }


def run_episode(job: Job, cfg: DaggerConfig, model: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """One closed-loop episode driven by ``model``, labelled by the shadow operator; (windows, summary)."""
    from autoop.eval.metrics import facing_angle_error
    from autoop.model.inputs import human_rows, past_rows
    from autoop.runtime import RuntimeConfig, StreamingPredictor

    m, n = model.config.past_frames, model.config.future_frames
    start = start_episode(job, cfg.episodes.embodiment, cfg.episodes.scenario, cfg.episodes.operators)
    robot, obs, volume, human, head, shadow = (start.robot, start.obs, start.volume, start.human, start.head,
                                               start.operator)
    # the shadow draws from a stream of its own: the episode (the person, the model) does not depend on
    # how the labels are made, so two labelling rules compare on the same episodes. A population's
    # operator keeps its decision generator (one reaction drawn per situation, as when it drives): every
    # label copy inherits the reactions the shadow has drawn so far and draws the next one as it would.
    shadow.rng = np.random.default_rng([job.seed, 0x5AD0])
    try:
        predictor = StreamingPredictor(model, job.mood, RuntimeConfig(**{**dict(cfg.runtime), "seed": job.seed}),
                                       playable=robot.capabilities().behaviors)
        steps = round(job.seconds / DT)
        humans, robots, tracked, axes, walk = [], [], [], [], []
        last_tracked = head.copy()
        pending: list[tuple[int, ScriptedOperator, list]] = []
        done: list[tuple[int, dict]] = []
        fell_at = None
        for k in range(steps):
            t = k * DT
            inside = volume.contains(head[:2])
            if inside:
                last_tracked = head.copy()
            local = to_heading_frame(head, obs.root_pose) if inside else None
            if k >= m and (k - m) % cfg.label_every == 0 and k + n <= steps:
                pending.append((k, copy.deepcopy(shadow), []))
            for _start, op, frames in pending:
                frames.append(op.act(t, local, obs.velocity, obs.mode))
            for item in [p for p in pending if len(p[2]) == n]:
                pending.remove(item)
                done.append((item[0], item[2]))
            frame = predictor.step(t, obs.root_pose, head if inside else None)
            shadow.act(t, local, obs.velocity, obs.mode)  # perceives and keeps its timers; its output is unused
            shadow.take_over(frame.axes, frame.mode, t, frame.behavior)
            humans.append(last_tracked)
            robots.append(obs.root_pose.copy())
            tracked.append(inside)
            axes.append(frame.axes)
            walk.append(frame.mode == "walk")
            robot.apply(frame)
            obs = robot.step()
            head = human.step(DT, obs.root_pose)
            robot.set_human(head)
            if obs.fallen:
                fell_at = k + 1
                break
    finally:
        robot.close()
    if fell_at is not None:  # the seconds before a fall are ordinary driving; the tipping over is not
        keep = fell_at - round(FALL_MARGIN / DT)
        done = [(s, chunk) for s, chunk in done if s + n <= keep]
    h = human_rows(np.array(humans), np.array(robots), np.array(tracked, dtype=bool))
    p = past_rows(np.array(axes), np.array(walk, dtype=bool))
    windows = (_label_windows(h, p, [s for s, _ in done], [c for _, c in done], m, mood_index(job.mood), job.index)
               if done else None)
    summary = {"job": job.index, "mood": job.mood, "operator": operator_name(shadow), "seconds": len(axes) * DT,
               "fell": fell_at is not None, "windows": len(done), "fae_deg": facing_angle_error(np.array(robots), np.array(humans)),
               "walk_fraction": float(np.mean(walk)),
               "label_walk_fraction": float(np.mean(windows["mode"] == MODES.index("walk"))) if done else float("nan")}
    return windows, summary


_MODEL: Any = None


def _init(checkpoint: str, threads: int) -> None:
    global _MODEL  # noqa: PLW0603 - one per worker process: the process owns it
    import torch

    from autoop.model import load_checkpoint

    torch.set_num_threads(threads)
    _MODEL = load_checkpoint(checkpoint)[0]


def _run(args: tuple[Job, DaggerConfig]) -> tuple[dict | None, dict]:
    return run_episode(args[0], args[1], _MODEL)


@dataclass
class DaggerReport:
    out: str
    episodes: int
    windows: int
    falls: int
    per_mood: dict[str, dict[str, float]]


def collect_round(cfg: DaggerConfig, out: str | Path, workers: int | None = None,
                  progress: Callable[[Iterable, int], Iterable] | None = None,
                  backend: Backend | None = None) -> DaggerReport:
    """Run every episode of the round and save its label windows to ``out`` (an ``.npz``; refused if it
    exists: rounds are never overwritten)."""
    out = Path(out)
    if out.exists():
        raise AutoOpError(f"{out}: already exists; a DAgger round is written once (choose a new file)")
    jobs = plan_jobs(cfg.episodes)
    items = [(j, cfg) for j in jobs]
    if (workers or os.cpu_count() or 1) == 1 and (backend is None or backend.kind == "process"):
        _init(cfg.checkpoint, 1)
        results: Iterable = (_run(i) for i in items)
    else:
        results = imap_unordered(_run, items, workers, backend, initializer=_init, initargs=(cfg.checkpoint, 1))
    parts, summaries = [], []
    # in the plan's order, whichever worker finished first: the round's windows are the same file every time
    ordered = in_order(progress(results, len(items)) if progress else results, [j.index for j in jobs],
                       key=lambda ws: ws[1]["job"])
    for w, s in ordered:
        summaries.append(s)
        if w is not None:
            parts.append(w)
    if not parts:
        raise AutoOpError("the round gave no label window (episodes shorter than M + N frames?)")
    arrays = {f: np.concatenate([p[f] for p in parts]) for f in WINDOW_FIELDS}
    per_mood: dict[str, dict[str, float]] = {}
    for mood in dict.fromkeys(s["mood"] for s in summaries):  # summaries are in the plan's order
        mine = [s for s in summaries if s["mood"] == mood]
        per_mood[mood] = {k: float(np.mean([s[k] for s in mine])) for k in
                          ("fae_deg", "walk_fraction", "label_walk_fraction")}
        per_mood[mood]["falls"] = float(sum(s["fell"] for s in mine))
    meta = {"config": {"checkpoint": cfg.checkpoint, "label_every": cfg.label_every, "runtime": dict(cfg.runtime),
                       "episodes": {**asdict(cfg.episodes), "minutes": dict(cfg.episodes.minutes)}},
            "episodes": summaries, "per_mood": per_mood}
    save_windows(out, arrays, meta)
    return DaggerReport(str(out), len(summaries), len(arrays["human"]), sum(s["fell"] for s in summaries), per_mood)


def save_windows(path: str | Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
    """Write label windows (the :class:`~autoop.train.windows.WindowSet` fields) and their metadata."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        np.savez_compressed(fh, **{f: arrays[f] for f in WINDOW_FIELDS},
                            meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8))


def _read(path: Path, fields: tuple[str, ...], optional: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """The arrays ``fields`` of a window file, and those of ``optional`` it holds; AutoOpError if unreadable."""
    try:
        with np.load(path) as z:
            return {f: z[f] for f in fields + tuple(o for o in optional if o in z.files)}
    except (OSError, ValueError, KeyError) as e:
        raise AutoOpError(f"{path}: not a readable DAgger window file ({e})") from None


def load_windows(path: str | Path, past: int, future: int):
    """The :class:`~autoop.train.windows.WindowSet` of a DAgger round file, checked against M and N."""
    from autoop.train.windows import WindowSet

    path = Path(path)
    w = WindowSet(**_read(path, WINDOW_FIELDS))
    if w.past_frames != past or w.future_frames != future or w.human.shape[2] != 8 or w.past.shape[2] != 11:
        raise AutoOpError(f"{path}: windows of M={w.past_frames}, N={w.future_frames}; the model needs M={past}, "
                          f"N={future}")
    for name in ("human", "past", "future"):
        if not np.isfinite(getattr(w, name)).all():
            raise AutoOpError(f"{path}: non-finite values in {name}")
    return w


def window_operators(path: str | Path) -> np.ndarray:
    """``(windows,)`` the id of the operator who labelled each window of a round file (its ``meta.operator``
    as :func:`~autoop.hri.population.operator_name` writes it: a population's profile name, or
    ``scripted-<mood>``), from the round's per-episode summaries; ``""`` where the file names none (a
    window file written by hand, or without summaries)."""
    path = Path(path)
    z = _read(path, ("episode",), optional=("meta",))
    try:
        meta = json.loads(z["meta"].tobytes().decode()) if "meta" in z else {}
    except ValueError as e:
        raise AutoOpError(f"{path}: meta: not JSON ({e})") from None
    summaries = meta.get("episodes", []) if isinstance(meta, dict) else []
    try:
        of_job = {int(s["job"]): str(s["operator"]) for s in summaries}
    except (TypeError, KeyError, ValueError) as e:
        raise AutoOpError(f"{path}: meta.episodes: expected one summary with 'job' and 'operator' per episode "
                          f"({e!r})") from None
    return np.array([of_job.get(int(e), "") for e in z["episode"]], dtype=object)


def file_fingerprint(path: str | Path) -> str:
    """sha256 of a window file's bytes (recorded with a run trained on it)."""
    return "sha256:" + file_sha256(path)
