"""Training windows cut from recorded episodes (docs/model.md, "Samples").

A window at frame ``k`` of an episode (the "now" frame is ``k - 1``, the first future frame ``k``):

* ``human (M, 8)``: head poses of frames ``k-M..k-1`` in the robot-heading frame of *each frame's own*
  robot pose (x forward, y left, z up, metres; canonical quaternion w-x-y-z) + the tracked flag (1/0).
* ``past (M, 11)``: the 10 command channels of frames ``k-M..k-1`` + the mode flag (walk = 1, stand = 0).
* ``future (N, 10)``: the 10 command channels of frames ``k..k+N-1`` (the diffusion target).
* ``behavior``: id of the first behavior event in ``k..k+N-1``, else 0 (``none``).
* ``mode``: mode index (``interface.MODES``) of the majority of frames ``k..k+N-1``, ties broken by the
  last frame's mode.
* ``mood``: ``interface.mood_index`` of the episode's mood.

Windows start at every ``stride``-th frame with a full past and a full future inside the episode; in a
teleoperated episode only where the future frames are all the operator's own (:mod:`autoop.data.interventions`).
Everything is vectorized: per-frame features are computed once per episode, windows are gathered by fancy indexing.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from autoop.data.episode import Episode
from autoop.data.human_only import is_human_only
from autoop.data.interventions import label_mask, windows_with_labels
from autoop.data.store import Dataset
from autoop.errors import DatasetError
from autoop.model.inputs import human_rows, past_rows
from interface import MODES, NUM_BEHAVIOR_CLASSES, mood_index

#: Mode flag in the past-command features: 1.0 where the frame's mode is this one.
WALK: int = MODES.index("walk")
#: Largest class weight (docs/model.md, "Losses").
MAX_CLASS_WEIGHT: float = 50.0


@dataclass(frozen=True, eq=False)
class WindowSet:
    """S training windows as arrays (raw units; see the module docstring for frames and channels).

    Attributes:
        human: ``(S, M, 8)`` float32.
        past: ``(S, M, 11)`` float32.
        future: ``(S, N, 10)`` float32.
        behavior: ``(S,)`` int64 behavior class id (0 = none).
        mode: ``(S,)`` int64 mode index.
        mood: ``(S,)`` int64 mood index.
        episode: ``(S,)`` int64 index of the window's episode (in the dataset, or the list given).
        start: ``(S,)`` int64 frame ``k`` of the window in its episode (its first future frame).
    """

    human: np.ndarray
    past: np.ndarray
    future: np.ndarray
    behavior: np.ndarray
    mode: np.ndarray
    mood: np.ndarray
    episode: np.ndarray
    start: np.ndarray

    def __post_init__(self) -> None:
        s = self.human.shape[0]
        for f in fields(self):
            arr = getattr(self, f.name)
            if arr.shape[0] != s:
                raise ValueError(f"WindowSet.{f.name}: {arr.shape[0]} windows, human has {s}")

    def __len__(self) -> int:
        return int(self.human.shape[0])

    @property
    def past_frames(self) -> int:
        """M."""
        return int(self.human.shape[1])

    @property
    def future_frames(self) -> int:
        """N."""
        return int(self.future.shape[1])

    def take(self, index: np.ndarray) -> WindowSet:
        """The windows at ``index`` (an integer array or a boolean mask), as a new set."""
        return WindowSet(**{f.name: getattr(self, f.name)[index] for f in fields(self)})

    def arrays(self) -> dict[str, np.ndarray]:
        """The model's batch keys (``human, past, future, behavior, mode, mood``) -> arrays."""
        return {k: getattr(self, k) for k in ("human", "past", "future", "behavior", "mode", "mood")}


def concat_windows(sets: Sequence[WindowSet]) -> WindowSet:
    """The windows of ``sets`` in order, as one set (all of one M and N)."""
    if not sets:
        raise ValueError("concat_windows: no window sets")
    if len({(w.past_frames, w.future_frames) for w in sets}) != 1:
        raise ValueError("concat_windows: window sets of different M or N")
    return WindowSet(**{f.name: np.concatenate([getattr(w, f.name) for w in sets]) for f in fields(WindowSet)})


def window_labels(future_behavior: np.ndarray, future_mode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The discrete labels of windows from their N future frames' ``(S, N)`` behavior ids and mode indices:
    the first behavior event (0 = none) and the majority mode, ties broken by the last frame's mode."""
    beh = np.asarray(future_behavior, dtype=np.int64)
    modes = np.asarray(future_mode, dtype=np.int64)
    has = beh != 0
    first = np.argmax(has, axis=1)
    behavior = np.where(has.any(axis=1), beh[np.arange(len(first)), first], 0)
    counts = np.stack([(modes == c).sum(axis=1) for c in range(len(MODES))], axis=1)  # (S, C)
    last = modes[:, -1]
    last_is_max = counts[np.arange(len(last)), last] == counts.max(axis=1)
    mode = np.where(last_is_max, last, np.argmax(counts, axis=1))
    return behavior.astype(np.int64), mode.astype(np.int64)


def _empty(m: int, n: int) -> WindowSet:
    z = np.zeros((0,), dtype=np.int64)
    return WindowSet(np.zeros((0, m, 8), np.float32), np.zeros((0, m, 11), np.float32),
                     np.zeros((0, n, 10), np.float32), z, z.copy(), z.copy(), z.copy(), z.copy())


def frame_features(episode: Episode) -> tuple[np.ndarray, np.ndarray]:
    """Per-frame model inputs of one episode: human ``(T, 8)`` and past-command ``(T, 11)`` float32 rows
    (:mod:`autoop.model.inputs`, the same rows the runtime builds tick by tick)."""
    return (human_rows(episode.human_pose, episode.robot_pose, episode.human_tracked),
            past_rows(episode.commands.axes, episode.commands.mode == WALK))


def _check_sizes(past: int, future: int, stride: int) -> None:
    for name, v in (("past", past), ("future", future), ("stride", stride)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 1:
            raise ValueError(f"windows: {name} must be a positive integer, got {v!r}")


def make_windows(episodes: Sequence[Episode], past: int, future: int, *, stride: int = 1,
                 episode_ids: Sequence[int] | None = None) -> WindowSet:
    """All windows of ``episodes`` with M = ``past`` and N = ``future`` frames, one every ``stride`` frames.

    ``episode_ids`` (default ``0..len-1``) is recorded per window, e.g. the episodes' dataset indices.
    Episodes shorter than ``past + future`` frames give no window.
    """
    _check_sizes(past, future, stride)
    ids = list(range(len(episodes))) if episode_ids is None else [int(i) for i in episode_ids]
    if len(ids) != len(episodes):
        raise ValueError(f"windows: {len(ids)} episode ids for {len(episodes)} episodes")
    human_rows, past_rows, axes_rows, mode_rows, beh_rows = [], [], [], [], []
    starts, local, owner, moods = [], [], [], []
    offset = 0
    for ep_id, ep in zip(ids, episodes):
        t = len(ep)
        k = np.arange(past, t - future + 1, stride, dtype=np.int64)
        # teleoperated episodes: only windows whose future is the operator's own commands (not the model's
        # frames of a shared-autonomy session, not a dead-man stand); others keep every window
        k = windows_with_labels(label_mask(ep.meta.extra, t, f"episode {ep_id}"), k, future)
        h, p = frame_features(ep)
        human_rows.append(h)
        past_rows.append(p)
        axes_rows.append(np.asarray(ep.commands.axes, dtype=np.float32))
        mode_rows.append(np.asarray(ep.commands.mode, dtype=np.int64))
        beh_rows.append(np.asarray(ep.commands.behavior, dtype=np.int64))
        starts.append(k + offset)
        local.append(k)
        owner.append(np.full(k.shape, ep_id, dtype=np.int64))
        moods.append(np.full(k.shape, mood_index(ep.meta.mood), dtype=np.int64))
        offset += t
    if not episodes or sum(len(s) for s in starts) == 0:
        return _empty(past, future)
    human_all = np.concatenate(human_rows)
    past_all = np.concatenate(past_rows)
    axes_all = np.concatenate(axes_rows)
    mode_all = np.concatenate(mode_rows)
    beh_all = np.concatenate(beh_rows)
    k_global = np.concatenate(starts)
    past_idx = k_global[:, None] + np.arange(-past, 0, dtype=np.int64)[None, :]
    fut_idx = k_global[:, None] + np.arange(future, dtype=np.int64)[None, :]

    behavior, mode = window_labels(beh_all[fut_idx], mode_all[fut_idx])

    return WindowSet(
        human=human_all[past_idx],
        past=past_all[past_idx],
        future=axes_all[fut_idx],
        behavior=behavior.astype(np.int64),
        mode=mode,
        mood=np.concatenate(moods),
        episode=np.concatenate(owner),
        start=np.concatenate(local),
    )


def load_episodes(dataset: Dataset, indices: Sequence[int]) -> list[Episode]:
    """Episodes ``indices`` of ``dataset``, loaded in the given order."""
    return [dataset.episode(int(i)) for i in indices]


def dataset_windows(dataset: Dataset, indices: Sequence[int], past: int, future: int, *,
                    stride: int = 1) -> WindowSet:
    """Windows of the dataset's episodes ``indices`` (each window records its dataset episode index)."""
    return make_windows(load_episodes(dataset, indices), past, future, stride=stride, episode_ids=indices)


# --------------------------------------------------------------------------------------------- split


@dataclass(frozen=True)
class Split:
    """Episode indices of each split, each sorted ascending; disjoint."""

    train: tuple[int, ...]
    val: tuple[int, ...]
    test: tuple[int, ...]

    def to_dict(self) -> dict[str, list[int]]:
        return {"train": list(self.train), "val": list(self.val), "test": list(self.test)}


def _metas(source: Dataset | Sequence[Episode]) -> tuple[str, list[Any]]:
    if isinstance(source, Dataset):
        return str(source.root), [e.meta for e in source.episodes]
    return "<episodes>", [e.meta for e in source]


def split_episodes(source: Dataset | Sequence[Episode], seed: int, val_fraction: float) -> Split:
    """Train/validation/test episode indices.

    Test: episodes with ``meta.extra["split"] == "test"`` (held out). The rest (``"train"``, or no split
    recorded, e.g. imported CSV logs) is cut by episode into train and validation: per mood, a seeded
    ``round(val_fraction * count)`` episodes (at least one where the mood has two or more episodes and
    ``val_fraction > 0``) go to validation. The same source, seed and fraction give the same split.
    Episodes of a dataset in quarantine (:attr:`Dataset.quarantine`) and human-only tracks
    (``meta.extra["human_only"]``: a person's motion without an operator, :mod:`autoop.data.human_only`)
    are in none of the three: there are no operator commands to imitate or to validate on.
    """
    if isinstance(val_fraction, bool) or not 0.0 <= float(val_fraction) < 1.0:
        raise ValueError(f"split: val_fraction must be in [0, 1), got {val_fraction!r}")
    where, metas = _metas(source)
    held = set(source.quarantine) if isinstance(source, Dataset) else set()
    test, pool = [], []
    for i, m in enumerate(metas):
        if i in held or is_human_only(m):  # in quarantine (autoop data quarantine), or no operator: in no split
            continue
        s = m.extra.get("split", "train")
        if s == "test":
            test.append(i)
        elif s == "train":
            pool.append(i)
        else:
            raise DatasetError(where, f"episode {i}: meta.extra split {s!r} is neither 'train' nor 'test'")
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED]))
    val: list[int] = []
    for mood in sorted({metas[i].mood for i in pool}):
        members = [i for i in pool if metas[i].mood == mood]
        n_val = round(val_fraction * len(members))
        if val_fraction > 0 and len(members) >= 2:
            n_val = min(max(n_val, 1), len(members) - 1)
        else:
            n_val = 0
        val.extend(int(i) for i in rng.permutation(members)[:n_val])
    val_set = set(val)
    return Split(train=tuple(i for i in pool if i not in val_set), val=tuple(sorted(val)), test=tuple(test))


# --------------------------------------------------------------------------------------------- weights


def class_weights(labels: np.ndarray, num_classes: int, cap: float = MAX_CLASS_WEIGHT,
                  repeats: np.ndarray | None = None) -> np.ndarray:
    """Square-root inverse-frequency weights ``(num_classes,)`` float32 over ``labels`` (docs/model.md, "Losses").

    ``sqrt(n_max / n_c)`` for the classes that occur (the most frequent class gets 1), capped at ``cap``.
    Plain inverse frequency (each class the same total weight) was measured to be too strong here: ``none``
    is ~98% of the behavior targets, so it got weight ~0.001 against 0.2-3 for the events and the head is
    pushed to predict an event in most windows; the square root keeps the rare events ~20-40x heavier than
    ``none`` without making every window an event. Classes that never occur get 1.0: they are never a
    training target and 1.0 keeps a validation loss on them finite. ``repeats`` (one non-negative integer
    per label) counts each label that many times.
    """
    labels = np.asarray(labels, dtype=np.int64).reshape(-1)
    if labels.size and (labels.min() < 0 or labels.max() >= num_classes):
        raise ValueError(f"class weights: labels must be in 0..{num_classes - 1}")
    if repeats is not None and np.shape(repeats) != labels.shape:
        raise ValueError(f"class weights: {labels.size} labels and {np.size(repeats)} repeats")
    counts = np.bincount(labels, weights=repeats, minlength=num_classes).astype(np.float64)
    weights = np.ones(num_classes, dtype=np.float64)
    seen = counts > 0
    if seen.any():
        weights[seen] = np.minimum(np.sqrt(counts[seen].max() / counts[seen]), cap)
    return weights.astype(np.float32)


def behavior_weights(windows: WindowSet, repeats: np.ndarray | None = None) -> np.ndarray:
    """``(16,)`` behavior class weights of the training windows (each counted ``repeats`` times)."""
    return class_weights(windows.behavior, NUM_BEHAVIOR_CLASSES, repeats=repeats)


def mode_weights(windows: WindowSet, repeats: np.ndarray | None = None) -> np.ndarray:
    """``(2,)`` mode class weights of the training windows (each counted ``repeats`` times)."""
    return class_weights(windows.mode, len(MODES), repeats=repeats)


# --------------------------------------------------------------------------------------------- fingerprint


def _canonical(obj: Any) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=True).encode("utf-8")


def data_fingerprint(source: Dataset | Sequence[Episode]) -> str:
    """``sha256:<hex>`` of what the training data is.

    For a :class:`Dataset`: its ``meta/info.json`` content and every committed episode's row (index,
    length, frame range, metadata, per-episode feature stats and frame-data checksums) and the episodes in
    quarantine, so an appended, removed, re-recorded, edited or quarantined episode changes it without
    reading any frame data. For a list of episodes: their metadata and arrays.
    """
    h = hashlib.sha256()
    if isinstance(source, Dataset):
        h.update(_canonical({"info": source.info}))
        for e in source.episodes:
            row = {"index": e.index, "length": e.length, "from": e.from_index, "to": e.to_index,
                   "meta": e.meta.to_dict(), "stats": e.stats}
            if e.checksums is not None:  # the frame data itself (episodes written before checksums: as before)
                row["checksums"] = e.checksums
            h.update(_canonical(row))
        if source.quarantine:  # what is set aside changes the data (a dataset without quarantine: as before)
            h.update(_canonical({"quarantine": sorted(source.quarantine)}))
    else:
        for ep in source:
            h.update(_canonical({"meta": ep.meta.to_dict(), "length": len(ep)}))
            for arr in (ep.human_pose, ep.robot_pose, ep.human_tracked, ep.commands.t, ep.commands.axes,
                        ep.commands.mode, ep.commands.behavior):
                h.update(np.ascontiguousarray(arr).tobytes())
    return "sha256:" + h.hexdigest()
