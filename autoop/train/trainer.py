"""The training loop: windows -> normalizer and class weights -> AdamW steps with an EMA copy -> checkpoints.

Reproducibility: every random draw of step ``s`` (batch order, height augmentation, diffusion steps and
noise, condition masks, dropout) comes from generators seeded by ``(seed, s)``, so a run resumed from a
checkpoint at step ``s`` continues exactly as the uninterrupted run would, and the RNG state to save is the
seed and the step. The batch order is a seeded permutation of the training windows per epoch.

Interrupts: Ctrl-C (SIGINT) is handled at the next step boundary: the state at the last finished step is
saved, then KeyboardInterrupt is raised. Each file is written atomically, ``train_state.json`` last (the
commit record); a rerun of the same command resumes from it. A rerun with other data or another config
(anything but ``steps``) into the same run directory is refused.

Under ``torchrun`` (``WORLD_SIZE`` > 1) each process trains on its share of every batch, with the gradients
averaged by ``DistributedDataParallel`` (:mod:`autoop.train.distributed`); rank 0 alone writes the run, and
the ranks agree on stopping after each step so that Ctrl-C stops them all at the same step.
"""

from __future__ import annotations

import copy
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from autoop.data.human_only import human_only_episodes
from autoop.data.store import Dataset
from autoop.errors import DatasetError
from autoop.model.config import ModelConfig
from autoop.model.normalization import Normalizer
from autoop.train.augment import augment_batch
from autoop.train.config import TrainConfig
from autoop.train.distributed import World, join, world_from_env, wrap
from autoop.train.history import LOSS_KEYS, History
from autoop.train.state import (
    STATE_JSON,
    RunError,
    load_train_state,
    read_state_json,
    save_train_state,
)
from autoop.train.windows import (
    Split,
    WindowSet,
    behavior_weights,
    concat_windows,
    data_fingerprint,
    dataset_windows,
    mode_weights,
    split_episodes,
)
from interface import BEHAVIOR_NAMES, MOODS, mood_behavior_mask

#: Stream tags mixed into the per-step seeds, one per use.
_BATCH, _AUG, _MODEL, _TORCH, _VAL = 1, 2, 3, 4, 5


def stream_seed(seed: int, *tags: int) -> int:
    """A 63-bit seed for the random stream ``tags`` (e.g. ``(_MODEL, step)``) of run seed ``seed``."""
    return int(np.random.SeedSequence([int(seed) & 0xFFFFFFFFFFFFFFFF, *tags]).generate_state(2, np.uint64)[0]
               >> np.uint64(1))


@dataclass(frozen=True)
class TrainData:
    """Everything the loop needs from the dataset, computed before anything is written."""

    dataset: str
    fingerprint: str
    split: Split
    train: WindowSet
    val: WindowSet
    #: with ``condition_on_operator``: the operator ids (sorted) and each window's row in that table
    #: (0: any operator; a row of ``extra_windows``: its labeller's, or 0), else empty and None
    operators: tuple[str, ...] = ()
    train_operator: np.ndarray | None = None
    val_operator: np.ndarray | None = None
    #: the row of ``train`` each draw of an epoch takes, when a window file is given more than once (a
    #: round weighted k-fold is drawn k times as often, its windows held once); None: every row once
    draws: np.ndarray | None = None

    @property
    def draws_per_epoch(self) -> int:
        """Training windows drawn per epoch, repeats included."""
        return len(self.train) if self.draws is None else len(self.draws)

    def repeats(self) -> np.ndarray | None:
        """``(len(train),)`` how often each training row is drawn per epoch (None: once each)."""
        return None if self.draws is None else np.bincount(self.draws, minlength=len(self.train))


@dataclass(frozen=True)
class TrainResult:
    """What a call to :func:`train` did.

    Attributes:
        run_dir: the run directory.
        step: steps trained in total.
        start_step: step the call started from (0 for a fresh run).
        train_windows, val_windows: window counts.
        last_train: mean training losses of the last logged interval (None if no step ran).
        last_val: the last validation losses (None without validation windows).
        seconds: wall time of the training steps of this call.
    """

    run_dir: Path
    step: int
    start_step: int
    train_windows: int
    val_windows: int
    last_train: dict[str, float] | None
    last_val: dict[str, float] | None
    seconds: float


def prepare_data(data: str | Path, config: TrainConfig, model_cfg: ModelConfig, seed: int) -> TrainData:
    """Open the dataset, split it and cut the windows (M, N of ``model_cfg``); DatasetError if unusable."""
    ds = Dataset.open(data)
    split = split_episodes(ds, seed, config.val_fraction)
    if not split.train:
        human_only = human_only_episodes(ds)
        if human_only:
            raise DatasetError(ds.root, f"no training episodes: {len(human_only)} of its {len(ds.usable)} usable "
                                        "episode(s) are human-only tracks (imported with --human-only: no operator "
                                        "commands to imitate; they serve evaluation only) and the rest, if any, are "
                                        "in the test split; train on operator logs or collected sessions")
        raise DatasetError(ds.root, "no training episodes (every episode is in the test split, or none exist)")
    m, n = model_cfg.past_frames, model_cfg.future_frames
    train = dataset_windows(ds, split.train, m, n, stride=config.stride)
    if len(train) == 0:
        raise DatasetError(ds.root, f"no training window: every training episode is shorter than "
                                    f"{m + n} frames (M + N)")
    val = dataset_windows(ds, split.val, m, n, stride=config.stride)
    operators: tuple[str, ...] = ()
    rows: tuple[np.ndarray | None, np.ndarray | None] = (None, None)
    if config.condition_on_operator:
        operators, rows = _operator_rows(ds, split.train, train, val)
    fingerprint = data_fingerprint(ds)
    draws = None
    if config.extra_windows:
        from autoop.hri.dagger import file_fingerprint, load_windows

        # a file given k times (a round weighted k-fold) is read, hashed and held once and drawn k times as
        # often: the draws of an epoch are those of the files' windows concatenated in the order given
        loaded = {p: (load_windows(p, m, n), file_fingerprint(p)) for p in dict.fromkeys(config.extra_windows)}
        n_own = len(train)
        first_row, row = {}, n_own
        for p, (w, _) in loaded.items():
            first_row[p], row = row, row + len(w)
        train = concat_windows([train, *(w for w, _ in loaded.values())])
        fingerprint = "+".join([fingerprint, *(loaded[p][1] for p in config.extra_windows)])
        if len(loaded) < len(config.extra_windows):
            draws = np.concatenate([np.arange(n_own), *(first_row[p] + np.arange(len(loaded[p][0]))
                                                         for p in config.extra_windows)])
        if rows[0] is not None:  # each label window as the operator who labelled it, if the table has it
            rows = (np.concatenate([rows[0], *(_label_rows(p, operators) for p in loaded)]), rows[1])
    for w in (train, val):
        _check_behaviors(ds, w)
    return TrainData(str(ds.root), fingerprint, split, train, val, operators, *rows, draws=draws)


def _label_rows(path: str, operators: tuple[str, ...]) -> np.ndarray:
    """Each window of a DAgger round file as a row of the operator table: the operator who labelled it
    (a population round records one per episode), or 0, any operator, for a labeller the training
    episodes do not have (the scripted operator, a file that names none)."""
    from autoop.hri.dagger import window_operators

    row = _operator_table(operators)
    return np.array([row.get(o, 0) for o in window_operators(path)], dtype=np.int64)


def _operator_table(operators: tuple[str, ...]) -> dict[str, int]:
    """Each operator id's row of the model's operator table (1-based: row 0 is "any operator")."""
    return {o: k + 1 for k, o in enumerate(operators)}


def _operator_rows(ds: Dataset, train_episodes: list[int], train: WindowSet,
                   val: WindowSet) -> tuple[tuple[str, ...], tuple[np.ndarray, np.ndarray]]:
    """The training episodes' operator ids (sorted) and each window's row in that table (1-based; a
    validation episode of an operator no training episode has gets 0, any operator)."""
    operators = tuple(sorted({ds.episodes[i].meta.operator for i in train_episodes}))
    if len(operators) < 2:
        raise DatasetError(ds.root, f"condition_on_operator: the training episodes have {len(operators)} operator "
                                    f"id(s) ({', '.join(operators) or 'none'}); conditioning needs at least two")
    row = _operator_table(operators)
    of_episode = np.array([row.get(e.meta.operator, 0) for e in ds.episodes], dtype=np.int64)
    return operators, (of_episode[train.episode], of_episode[val.episode])


def _check_behaviors(ds: Dataset, w: WindowSet) -> None:
    """DatasetError if a window's behavior is one its mood does not use (the model masks those classes)."""
    allowed = np.array([mood_behavior_mask(m) for m in MOODS], dtype=bool)
    bad = np.flatnonzero(~allowed[w.mood, w.behavior])
    if bad.size:
        i = int(bad[0])
        raise DatasetError(ds.root, f"episode {int(w.episode[i])}: behavior {BEHAVIOR_NAMES[int(w.behavior[i])]!r} "
                                    f"near frame {int(w.start[i])} is not used by mood {MOODS[int(w.mood[i])]!r} "
                                    "(interface.mood_behavior_mask)")


def run_identity(config: TrainConfig, model_cfg: ModelConfig, variant: str, seed: int,
                 data: TrainData) -> dict[str, Any]:
    """What a resume must match: everything that changes the weights except the number of steps."""
    cfg = config.to_dict()
    cfg.pop("steps")
    return {"variant": variant, "seed": int(seed), "train_config": cfg, "model_config": model_cfg.to_dict(),
            "data_fingerprint": data.fingerprint, "split": data.split.to_dict()}


def _with_later_fields(run_dir: Path, identity: dict[str, Any]) -> dict[str, Any]:
    """A saved run identity with its model config read as a checkpoint's is (:meth:`ModelConfig.from_dict`):
    fields added since it was saved (:data:`ADDED_LATER`) take the value that reproduces the old behavior,
    so a run saved before a field existed resumes under a config that leaves that field at its old value."""
    mc = identity.get("model_config")
    if not isinstance(mc, dict):
        return identity
    try:
        return {**identity, "model_config": ModelConfig.from_dict(mc).to_dict()}
    except ValueError as exc:
        raise RunError(run_dir / STATE_JSON, f"saved {exc}") from None


def check_run_dir(run_dir: Path, identity: dict[str, Any]) -> dict[str, Any] | None:
    """The saved state to resume from (None for a fresh run); RunError if ``run_dir`` is another run."""
    if run_dir.exists() and not run_dir.is_dir():
        raise RunError(run_dir, "exists and is not a directory")
    record = read_state_json(run_dir) if run_dir.is_dir() else None
    if record is None:
        if run_dir.is_dir() and any(p for p in run_dir.iterdir() if not p.name.startswith(".tmp-")):
            raise RunError(run_dir, f"directory is not empty and holds no training state ({STATE_JSON}); "
                                    "refusing to write into it")
        return None
    saved = _with_later_fields(run_dir, record["identity"])
    differ = sorted(k for k in set(saved) | set(identity) if saved.get(k) != identity.get(k))
    if differ:
        detail = []
        for k in differ:
            if k == "train_config" and isinstance(saved.get(k), dict):
                a, b = saved[k], identity[k]
                detail += [f"train_config.{f} {a.get(f)!r} -> {b.get(f)!r}" for f in sorted(set(a) | set(b))
                           if a.get(f) != b.get(f)]
            elif k == "model_config" and isinstance(saved.get(k), dict):
                a, b = saved[k], identity[k]
                detail += [f"model_config.{f} {a.get(f)!r} -> {b.get(f)!r}" for f in sorted(set(a) | set(b))
                           if a.get(f) != b.get(f)]
            elif k in ("variant", "seed", "world_size"):
                detail.append(f"{k} {saved.get(k)!r} -> {identity.get(k)!r}")
            else:
                detail.append(f"{k} differs")
        raise RunError(run_dir, "holds a run trained with other data or settings (" + "; ".join(detail)
                       + "); use another --out or delete it")
    return record


@contextmanager
def _sigint_flag() -> Iterator[dict[str, bool]]:
    """While active, SIGINT sets ``flag["stop"]`` instead of raising (main thread only)."""
    flag = {"stop": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(signum: int, frame: Any) -> None:
        flag["stop"] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


class _Ema:
    """Exponential moving average of a model's floating-point state (parameters and buffers)."""

    def __init__(self, model: torch.nn.Module, decay: float) -> None:
        self.decay = decay
        self.model = copy.deepcopy(model)
        self.model.eval()
        for p in self.model.parameters():
            p.requires_grad_(False)

    @torch.no_grad()
    def update(self, model: torch.nn.Module, step: int) -> None:
        """Parameters move toward ``model``'s by ``1 - decay``; buffers are copied."""
        d = min(self.decay, (1.0 + step) / (10.0 + step))
        for target, value in zip(self.model.parameters(), model.parameters(), strict=True):
            target.mul_(d).add_(value.detach(), alpha=1.0 - d)
        for target, value in zip(self.model.buffers(), model.buffers(), strict=True):
            target.copy_(value)


def _to_torch(w: WindowSet, operator: np.ndarray | None = None) -> dict[str, torch.Tensor]:
    out = {k: torch.from_numpy(np.ascontiguousarray(v)) for k, v in w.arrays().items()}
    if operator is not None:
        out["operator"] = torch.from_numpy(np.ascontiguousarray(operator))
    return out


def _val_subset(n: int, limit: int) -> np.ndarray:
    if n <= limit:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, limit).round().astype(np.int64))


@torch.no_grad()
def evaluate(model: torch.nn.Module, val: dict[str, torch.Tensor], seed: int, batch_size: int) -> dict[str, float]:
    """Mean losses over ``val`` windows, in eval mode with a generator seeded by ``seed`` (comparable
    across evaluations: the same diffusion steps and noise every time)."""
    was_training = model.training
    model.eval()
    g = torch.Generator().manual_seed(seed)
    n = len(val["mood"])
    sums = dict.fromkeys(LOSS_KEYS, 0.0)
    try:
        for lo in range(0, n, batch_size):
            batch = {k: v[lo:lo + batch_size] for k, v in val.items()}
            losses = model.loss(batch, generator=g)
            for k in LOSS_KEYS:
                sums[k] += float(losses[k]) * len(batch["mood"])
    finally:
        model.train(was_training)
    return {k: v / n for k, v in sums.items()}


def build_model(model_cfg: ModelConfig, data: TrainData, seed: int) -> torch.nn.Module:
    """The model with its normalizer and class weights fitted on the training windows, seeded init."""
    from autoop.model.model import CommandModel, continuous_target

    w, repeats = data.train, data.repeats()
    normalizer = Normalizer.fit(w.human, w.past, continuous_target(w.future, w.past, model_cfg), repeats)
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(stream_seed(seed, _MODEL, 0))
        return CommandModel(model_cfg, normalizer, torch.from_numpy(behavior_weights(w, repeats)),
                            torch.from_numpy(mode_weights(w, repeats)))


def train(data: str | Path, run_dir: str | Path, config: TrainConfig, *, variant: str = "ours", seed: int = 0,
          progress: bool = True, on_step: Callable[[int, dict[str, float]], None] | None = None) -> TrainResult:
    """Train (or resume) the run ``run_dir`` on dataset ``data``.

    Everything is checked (dataset, variant, config, run directory) before the first file is written.
    ``on_step(step, losses)`` is called after each finished step (for tests and tools). Under ``torchrun``
    the processes train it together (module docstring).
    """
    world = world_from_env()
    joined = join(world)
    try:
        return _train(data, run_dir, config, variant, seed, progress, on_step, world)
    finally:
        if joined:
            import torch.distributed as dist

            dist.destroy_process_group()


def _train(data: str | Path, run_dir: str | Path, config: TrainConfig, variant: str, seed: int, progress: bool,
           on_step: Callable[[int, dict[str, float]], None] | None, world: World) -> TrainResult:
    from autoop.model.checkpoint import save_checkpoint

    run_dir = Path(run_dir)
    model_cfg = config.model_config(variant)
    prepared = prepare_data(data, config, model_cfg, seed)
    if prepared.operators:
        model_cfg = replace(model_cfg, operators=prepared.operators)
    identity = run_identity(config, model_cfg, variant, seed, prepared)
    if world.distributed:  # another world size is another sequence of draws: not a resume of this run
        identity["world_size"] = world.size
    record = check_run_dir(run_dir, identity)

    model = build_model(model_cfg, prepared, seed)
    model.train()
    ema = _Ema(model, config.ema_decay)
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.AdamW(params, lr=config.lr, weight_decay=config.weight_decay)
    start = 0
    history = History()
    pending: dict[str, Any] = {"sums": dict.fromkeys(LOSS_KEYS, 0.0), "count": 0}
    if record is not None:
        load_train_state(run_dir, record, model=model, ema=ema.model, optimizer=optimizer)
        start = int(record["step"])
        history = History.read(run_dir).until(start)
        pending = record["loop"].get("pending", pending)
    result_args = {"run_dir": run_dir, "start_step": start, "train_windows": prepared.draws_per_epoch,
                   "val_windows": len(prepared.val)}
    if start >= config.steps:
        return TrainResult(step=start, last_train=history.train[-1] if history.train else None,
                           last_val=history.val[-1] if history.val else None, seconds=0.0, **result_args)

    train_t = _to_torch(prepared.train, prepared.train_operator)
    val_t = {k: v[torch.from_numpy(_val_subset(len(prepared.val), config.val_max_windows))]
             for k, v in _to_torch(prepared.val, prepared.val_operator).items()} if len(prepared.val) else None
    n_train = prepared.draws_per_epoch
    draws = None if prepared.draws is None else torch.from_numpy(prepared.draws)
    batch = min(config.batch_size, n_train)
    per_epoch = max(1, n_train // batch)
    # under torchrun: this rank's slice of each global batch, its own draws, the loss through DDP
    share = world.share(batch, n_train) if world.distributed else None
    rank_tags = (world.rank,) if world.distributed else ()
    loss_fn = wrap(model) if world.distributed else model.loss
    perm_epoch, perm = -1, np.arange(0)

    saved = {"step": start}

    def save(step: int) -> None:
        if not world.main:
            saved["step"] = step
            return
        run_dir.mkdir(parents=True, exist_ok=True)
        save_checkpoint(run_dir, ema.model, extra={
            "seed": int(seed), "steps": step, "data": prepared.dataset, "data_fingerprint": prepared.fingerprint,
            "split": prepared.split.to_dict(), "train_config": config.to_dict(),
            "train_windows": prepared.draws_per_epoch, "val_windows": len(prepared.val),
            "val_loss": history.val[-1] if history.val else None,
            **({"world_size": world.size} if world.distributed else {}),
        })
        history.write(run_dir)
        history.plot(run_dir, f"{variant}, seed {seed}")
        save_train_state(run_dir, step=step, model=model, ema=ema.model, optimizer=optimizer, identity=identity,
                         loop={"pending": pending})
        saved["step"] = step

    step = start
    t0 = time.perf_counter()
    from tqdm import tqdm

    bar = tqdm(total=config.steps, initial=start, desc="training", unit="step", file=sys.stderr,
               disable=not progress or not world.main, dynamic_ncols=True)
    try:
        with _sigint_flag() as flag:
            # distributed: stop on the ranks' agreement after a step (a rank's own flag may come a step late)
            stop = {"stop": False} if world.distributed else flag
            while step < config.steps and not stop["stop"]:
                s = step + 1
                epoch, pos = divmod(step, per_epoch)
                if epoch != perm_epoch:
                    perm = np.random.default_rng(stream_seed(seed, _BATCH, epoch)).permutation(n_train)
                    perm_epoch = epoch
                idx = torch.from_numpy(perm[pos * batch:(pos + 1) * batch])
                if draws is not None:
                    idx = draws[idx]
                b = augment_batch({k: v[idx] for k, v in train_t.items()}, height_aug=config.height_aug,
                                  command_aug=config.command_aug, command_aug_prob=config.command_aug_prob,
                                  past_std=model.normalizer.past_std, mode_aug_prob=config.mode_aug_prob,
                                  generator=torch.Generator().manual_seed(stream_seed(seed, _AUG, s)))
                if share is not None:
                    b = {k: v[share] for k, v in b.items()}
                with torch.random.fork_rng(devices=[]):
                    torch.manual_seed(stream_seed(seed, _TORCH, s, *rank_tags))
                    losses = loss_fn(b, generator=torch.Generator().manual_seed(
                        stream_seed(seed, _MODEL, s, *rank_tags)))
                    optimizer.zero_grad(set_to_none=True)
                    for group in optimizer.param_groups:
                        group["lr"] = config.lr_at(s)
                    losses["total"].backward()
                    if config.grad_clip > 0:
                        torch.nn.utils.clip_grad_norm_(params, config.grad_clip)
                    optimizer.step()
                ema.update(model, s)
                step = s
                values = {k: float(losses[k].detach()) for k in LOSS_KEYS}
                if world.distributed:
                    values, stop["stop"] = world.reduce(values, flag["stop"])
                for k in LOSS_KEYS:
                    pending["sums"][k] += values[k]
                pending["count"] += 1
                if step % config.log_every == 0 or step == config.steps:
                    history.train.append({"step": step, **{k: pending["sums"][k] / pending["count"]
                                                           for k in LOSS_KEYS}})
                    pending = {"sums": dict.fromkeys(LOSS_KEYS, 0.0), "count": 0}
                if val_t is not None and world.main and (step % config.eval_every == 0 or step == config.steps):
                    history.val.append({"step": step, **evaluate(ema.model, val_t, stream_seed(seed, _VAL),
                                                                 max(config.batch_size, 256))})
                    bar.set_postfix(loss=f"{values['total']:.3f}", val=f"{history.val[-1]['total']:.3f}")
                else:
                    bar.set_postfix(loss=f"{values['total']:.3f}")
                bar.update(1)
                if step % config.checkpoint_every == 0 or step == config.steps or stop["stop"]:
                    save(step)
                if on_step is not None:
                    on_step(step, values)
            if stop["stop"]:
                if saved["step"] != step or not (run_dir / STATE_JSON).exists():
                    save(step)
                if world.main:
                    print(f"autoop: interrupted at step {step}; state saved in {run_dir}, rerun the same command "
                          "to resume", file=sys.stderr)
                world.barrier()
                raise KeyboardInterrupt
    finally:
        bar.close()
    world.barrier()
    return TrainResult(step=step, last_train=history.train[-1] if history.train else None,
                       last_val=history.val[-1] if history.val else None, seconds=time.perf_counter() - t0,
                       **result_args)
