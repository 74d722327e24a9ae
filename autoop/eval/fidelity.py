"""The fidelity benchmark's rollouts: checkpoints and the scripted operator on the held-out set.

For every part of the set (:mod:`autoop.eval.fidelity_set`), embodiment, episode and evaluation seed
``0..S-1``, each checkpoint and the scripted operator drive the robot through the same closed loop as
``autoop eval`` (:func:`autoop.eval.run_jobs`) on the same replayed human motion with the same seed: the
comparisons are paired. Beside them the trivial reference, a robot that stands still at the episode's
start pose facing its start direction, is scored on the same human motion (exactly, without physics: a
standing robot's root does not move; its MSD, walk fraction, switches and behaviors are 0).

The scripted operator's rollouts do not depend on the checkpoint: they are cached in the set folder under
a hash of the code they depend on (:func:`code_version`: the embodiments, the operator, the rollout loop,
the interface, the MuJoCo version) and of the part's recorded motion, so benchmarking another checkpoint
runs only its own rollouts. A cached file that cannot be read is run again.
"""

from __future__ import annotations

import hashlib
import json
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autoop.atomic import atomic_path
from autoop.eval.evaluate import SCRIPTED, EvalJob, run_jobs
from autoop.eval.fidelity_set import FidelitySet
from autoop.eval.metrics import closest_approach, facing_angle_error, tracking_error
from autoop.eval.rollout import Rollout, start_pose
from autoop.runtime import RuntimeConfig
from autoop.scale import Backend

#: The trivial reference's policy name.
STAND_STILL: str = "stand-still"
#: Evaluation seeds per episode by default.
DEFAULT_SEEDS: int = 2


def code_version() -> str:
    """sha256 (12 hex) of the sources a scripted rollout depends on, and the MuJoCo version."""
    import mujoco

    import autoop
    import embodiments
    import interface

    h = hashlib.sha256(mujoco.__version__.encode())
    pkg = Path(autoop.__file__).parent
    files = [pkg / "hri" / "operator.py", pkg / "eval" / "rollout.py"]
    for root in (Path(embodiments.__file__).parent, Path(interface.__file__).parent):
        files += [f for f in root.rglob("*") if f.suffix in (".py", ".xml", ".json", ".npz") and f.is_file()]
    for f in sorted(files):
        try:
            name = f.relative_to(pkg.parent).as_posix()
        except ValueError:  # the packages installed apart
            name = f.name
        h.update(name.encode())
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def _save_rollout(path: Path, r: Rollout) -> None:
    meta = {"mood": r.mood, "policy": r.policy, "seed": r.seed, "modes": list(r.modes),
            "behaviors": [list(b) for b in r.behaviors], "fell": r.fell, "fall_time": r.fall_time,
            "policy_seconds": r.policy_seconds, "physics_seconds": r.physics_seconds,
            "policy_stats": r.policy_stats}
    extra = {} if r.head_poses is None else {"head_poses": r.head_poses}
    # a temporary of this writer's own (two benchmark runs on one set may cache the same rollout at once)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        np.savez(f, robot_poses=r.robot_poses, human_poses=r.human_poses, tracked=r.tracked, axes=r.axes,
                 meta=np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8), **extra)


def _load_rollout(path: Path) -> Rollout | None:
    """A cached rollout, or None when the file is missing or unreadable (it is then run again)."""
    try:
        with np.load(path) as z:
            meta = json.loads(z["meta"].tobytes().decode())
            return Rollout(meta["mood"], meta["policy"], int(meta["seed"]), z["robot_poses"], z["human_poses"],
                           z["tracked"].astype(bool), z["axes"], tuple(meta["modes"]),
                           tuple((float(t), str(b)) for t, b in meta["behaviors"]), bool(meta["fell"]),
                           meta["fall_time"], float(meta["policy_seconds"]), float(meta["physics_seconds"]),
                           dict(meta["policy_stats"]), z["head_poses"] if "head_poses" in z.files else None)
    except (OSError, ValueError, KeyError, TypeError):
        return None


@dataclass
class FidelityRun:
    """What the benchmark ran: ``rows`` (one per rollout: policy, embodiment, part, episode, seed, mood,
    the metrics of :meth:`Rollout.metrics`, behavior counts) and ``rollouts`` keyed by
    ``(policy, embodiment, part, episode, seed)`` (stand-still has no rollout)."""

    set_root: str
    set_version: str
    set_hash: str
    checkpoints: list[str]
    embodiments: list[str]
    seeds: int
    runtime: dict[str, Any]
    rows: list[dict[str, Any]] = field(default_factory=list)
    #: who the reference rows (policy ``scripted``) are: the scripted operator or a population's operators
    operators: str = "scripted"
    rollouts: dict[tuple, Rollout] = field(default_factory=dict)
    wall_s: dict[str, float] = field(default_factory=dict)


def _row(policy: str, emb: str, part: str, episode: int, r: Rollout) -> dict[str, Any]:
    counts: dict[str, int] = {}
    for _, b in r.behaviors:
        counts[b] = counts.get(b, 0) + 1
    return {"policy": policy, "embodiment": emb, "part": part, "episode": episode, "seed": r.seed, "mood": r.mood,
            "seconds": r.seconds, "fall_time": r.fall_time, **r.metrics(), "behavior_counts": counts}


def stand_still_rows(fset: FidelitySet, embodiments: Sequence[str]) -> list[dict[str, Any]]:
    """The trivial reference on every episode: the robot at the recording's start pose, never moving."""
    rows = []
    for part, ds in fset.parts.items():
        for i in range(len(ds)):
            e = ds.episode(i)
            human = e.human_pose.astype(np.float64)
            robot = np.repeat(start_pose(e)[None], len(human), axis=0)
            metrics = {"fae_deg": facing_angle_error(robot, human), "te_m": tracking_error(robot, human),
                       "msd": 0.0, "fell": 0.0, "behaviors_per_min": 0.0, "mode_switches_per_min": 0.0,
                       "walk_fraction": 0.0, "closest_m": closest_approach(robot, human),
                       "untracked_fraction": float(np.mean(~e.human_tracked))}
            for emb in embodiments:
                rows.append({"policy": STAND_STILL, "embodiment": emb, "part": part, "episode": i, "seed": 0,
                             "mood": e.meta.mood, "seconds": e.duration, "fall_time": None, **metrics,
                             "behavior_counts": {}})
    return rows


def run_fidelity(fset: FidelitySet, checkpoints: Sequence[str], embodiments: Sequence[str],
                 seeds: int = DEFAULT_SEEDS, runtime: RuntimeConfig | None = None, workers: int | None = None,
                 progress: Callable[[Iterable[dict], int], Iterable[dict]] | None = None,
                 backend: Backend | None = None, use_cache: bool = True,
                 operators: str = "scripted") -> FidelityRun:
    """Every rollout of the benchmark (see the module docstring); scripted rollouts from the cache where
    present (``use_cache``), the rest run and the scripted ones cached. ``operators``: the reference the
    checkpoints are paired with, the scripted operator or a population of :mod:`autoop.hri.population`
    (``"multimodal"``: one of its operators drawn per episode and seed, for models trained on such data)."""
    from autoop.hri.population import SCRIPTED as SCRIPTED_OPERATORS
    from autoop.hri.population import check_operators

    runtime = runtime or RuntimeConfig()
    if seeds < 1:
        raise ValueError(f"seeds: expected at least 1 evaluation seed, got {seeds}")
    check_operators(operators)
    from dataclasses import asdict

    out = FidelityRun(str(fset.root), fset.spec.version, fset.set_hash, [str(c) for c in checkpoints],
                      list(embodiments), seeds, asdict(runtime), operators=operators)
    version = code_version()
    for part, ds in fset.parts.items():
        # keyed by the code, the operators and this part's recorded motion: a rebuilt part never reads stale
        # rollouts (the scripted operator's folders keep their old names)
        kind = "" if operators == SCRIPTED_OPERATORS else f"-{operators}"
        cache = fset.root / "operator-rollouts" / f"{version}-{fset.part_hashes[part]}{kind}"
        jobs: list[EvalJob] = []
        for emb in embodiments:
            for i in range(len(ds)):
                for s in range(seeds):
                    path = cache / emb / part / f"e{i:03d}_s{s}.npz"
                    r = _load_rollout(path) if use_cache else None
                    if r is not None:
                        out.rows.append(_row(SCRIPTED, emb, part, i, r))
                        out.rollouts[(SCRIPTED, emb, part, i, s)] = r
                    else:
                        jobs.append(EvalJob(SCRIPTED, emb, i, s, None, runtime, True, operators))
                    jobs += [EvalJob(str(c), emb, i, s, None, runtime, True) for c in checkpoints]
        t0 = time.perf_counter()
        for row in run_jobs(ds.root, jobs, workers, progress, backend):
            r = row.pop("_rollout")
            key = (row["policy"], row["embodiment"], part, row["episode"], row["seed"])
            if row["policy"] == SCRIPTED:
                _save_rollout(cache / row["embodiment"] / part / f"e{row['episode']:03d}_s{row['seed']}.npz", r)
            out.rows.append(_row(row["policy"], row["embodiment"], part, row["episode"], r))
            out.rollouts[key] = r
        out.wall_s[part] = round(time.perf_counter() - t0, 1)
    out.rows += stand_still_rows(fset, embodiments)
    out.rows.sort(key=lambda r: (r["policy"], r["embodiment"], r["part"], r["episode"], r["seed"]))
    return out
