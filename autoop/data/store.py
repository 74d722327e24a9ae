"""AutoOp datasets on disk in the LeRobotDataset v3.0 layout, written with pyarrow.

Layout under the dataset root::

    data/chunk-000/file-000.parquet          frames (the columns of autoop.data.features)
    meta/info.json                           fps, features, counts, splits  (the commit record)
    meta/stats.json                          per-feature stats
    meta/tasks.parquet                       the five moods as tasks (task_index = index in MOODS)
    meta/episodes/chunk-000/file-000.parquet one row per episode, with our metadata columns
    meta/autoop.json                         schema version and the interface it was recorded with
    meta/quarantine.json                     (optional) episodes set aside, with why: an event log

Writes are atomic (:mod:`autoop.atomic`) and ordered so that ``meta/info.json`` is written last: an
append that crashes leaves new files that ``info.json`` does not count, which the reader ignores and
the next writer removes. Each flush writes *new* data and episode files; files already there are never
rewritten. Only the small aggregates (info, stats, tasks) are replaced.

Quarantine (issue 21): an episode is never removed. ``meta/quarantine.json`` is a log of events
(quarantine or release, with the reason and time), only ever extended; the episodes it holds in quarantine
stay on disk, untouched, and the readers (training, evaluation, ``autoop data info``/``plot``, the
dataset's stats) leave them out (:attr:`Dataset.usable`). Statistics are refused when not finite: a
writer never commits ``stats.json`` (or an episode) with a NaN or an infinity in it.
"""

from __future__ import annotations

import fcntl
import json
import math
import os
import time
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Self

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from autoop import __version__
from autoop.atomic import atomic_path, write_json
from autoop.data.checksums import CHECKSUM_PREFIX, episode_checksums, first_mismatch
from autoop.data.episode import Episode, EpisodeMeta
from autoop.data.features import (
    AUTOOP_FEATURES,
    FEATURES,
    FEATURES_BY_NAME,
    aggregate_stats,
    arrow_schema,
    feature_stats,
)
from autoop.errors import DatasetError
from interface import MOODS, SCHEMA_VERSION, CommandBatch, InterfaceError, schema_dict
from interface.timing import CONTROL_HZ

CODEBASE_VERSION = "v3.0"
CHUNKS_SIZE = 1000
DATA_FILES_SIZE_MB = 100
DATA_PATH = "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
EPISODES_PATH = "meta/episodes/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
#: Rough bytes per frame on disk before compression, to roll data files over near DATA_FILES_SIZE_MB.
_BYTES_PER_FRAME = 4 * (7 + 7 + 10) + 8 * 7 + 2

_META_COLUMNS = ("mood", "embodiment", "operator", "participant", "source")
QUARANTINE_PATH = "meta/quarantine.json"
_QUARANTINE_ACTIONS = ("quarantine", "release")


@dataclass(frozen=True)
class EpisodeInfo:
    """One row of ``meta/episodes``: where an episode lies and what it is."""

    index: int
    length: int
    meta: EpisodeMeta
    data_chunk: int
    data_file: int
    from_index: int
    to_index: int
    episodes_chunk: int
    episodes_file: int
    stats: dict[str, dict[str, list[float]]]
    #: sha256 of each frame feature's values (:mod:`autoop.data.checksums`); None for an episode written
    #: before checksums existed, which is read unchecked.
    checksums: dict[str, str] | None = None

    @property
    def data_path(self) -> str:
        return DATA_PATH.format(chunk_index=self.data_chunk, file_index=self.data_file)

    @property
    def duration(self) -> float:
        return self.length / CONTROL_HZ


def _next_slot(chunk: int, file: int) -> tuple[int, int]:
    file += 1
    if file >= CHUNKS_SIZE:
        return chunk + 1, 0
    return chunk, file


# --------------------------------------------------------------------------------------------- reading


class Dataset:
    """A committed AutoOp dataset, read back exactly as it was written.

    Use :meth:`open`. ``episodes`` lists :class:`EpisodeInfo` in index order; :meth:`episode` loads one.
    ``uncommitted`` lists files an interrupted append left behind (ignored here). ``quarantine`` maps the
    episodes held in quarantine to their event (``why``, ``time``); ``usable`` lists the others, which is
    what training, evaluation and ``autoop data info`` read.
    """

    def __init__(self, root: Path, info: dict[str, Any], episodes: list[EpisodeInfo], uncommitted: list[str],
                 quarantine_log: list[dict[str, Any]] | None = None) -> None:
        self.root = root
        self.info = info
        self.episodes = episodes
        self.uncommitted = uncommitted
        self.quarantine_log = list(quarantine_log or [])
        self.quarantine = _quarantine_state(self.quarantine_log)
        self._file_cache: tuple[str, pa.Table] | None = None
        #: Episodes whose frame data was read and matched its checksums in this object's life.
        self.verified: set[int] = set()

    @classmethod
    def open(cls, root: str | Path) -> Dataset:
        root = Path(root)
        if not root.is_dir():
            raise DatasetError(root, "no such dataset directory")
        info = _read_info(root)
        _check_autoop_meta(root)
        episodes, uncommitted = _read_episodes(root, info)
        return cls(root, info, episodes, uncommitted, _read_quarantine(root, len(episodes)))

    @property
    def usable(self) -> list[int]:
        """Indices of the episodes not in quarantine, ascending."""
        return [e.index for e in self.episodes if e.index not in self.quarantine]

    @property
    def fps(self) -> int:
        return int(self.info["fps"])

    @property
    def total_frames(self) -> int:
        return int(self.info["total_frames"])

    def __len__(self) -> int:
        return len(self.episodes)

    def __iter__(self) -> Iterator[Episode]:
        return (self.episode(i) for i in range(len(self)))

    def stats(self) -> dict[str, Any]:
        """Per-feature stats of the committed episodes (what ``meta/stats.json`` holds once committed).

        Computed from the per-episode stats in ``meta/episodes``, the source of truth, so that a
        ``stats.json`` left ahead of ``info.json`` by an interrupted append can never leak into a result.
        Episodes in quarantine are left out.
        """
        return _dataset_stats([e for e in self.episodes if e.index not in self.quarantine])

    def _table(self, rel: str) -> pa.Table:
        if self._file_cache is not None and self._file_cache[0] == rel:
            return self._file_cache[1]
        path = self.root / rel
        try:
            table = pq.read_table(path)
        except FileNotFoundError:
            raise DatasetError(path, "data file listed in meta/episodes is missing") from None
        except (pa.ArrowException, OSError) as e:
            raise DatasetError(path, f"corrupt parquet file ({e})") from None
        missing = [f.name for f in FEATURES if f.name not in table.column_names]
        if missing:
            raise DatasetError(path, f"missing column(s) {', '.join(missing)}")
        undeclared = [c for c in table.column_names if c not in FEATURES_BY_NAME]
        if undeclared:
            raise DatasetError(path, f"column(s) not declared in meta/info.json features: {', '.join(undeclared)}")
        self._file_cache = (rel, table)
        return table

    def columns(self, names: Iterable[str], episode: int | None = None,
                episodes: Iterable[int] | None = None) -> dict[str, np.ndarray]:
        """Raw columns as numpy arrays (vectors as ``(n, d)``), for one episode, the given ``episodes`` (e.g.
        :attr:`usable`) or the whole dataset."""
        names = list(names)
        for n in names:
            if n not in FEATURES_BY_NAME:
                raise DatasetError(self.root, f"unknown feature {n!r}; known: {', '.join(FEATURES_BY_NAME)}")
        if episode is not None:
            infos = [self.episodes[episode]]
        elif episodes is not None:
            infos = [self.episodes[i] for i in episodes]
        else:
            infos = self.episodes
        parts: dict[str, list[np.ndarray]] = {n: [] for n in names}
        for rel in dict.fromkeys(e.data_path for e in infos):
            table = self._table(rel)
            ep_idx = _column(table, "episode_index")
            in_file = [e for e in infos if e.data_path == rel]
            self._verify(rel, table, ep_idx, [e for e in in_file if e.index not in self.verified])
            wanted = np.isin(ep_idx, [e.index for e in in_file])
            for n in names:
                parts[n].append(_column(table, n)[wanted])
        return {n: (np.concatenate(v) if v else np.empty((0,))) for n, v in parts.items()}

    def _verify(self, rel: str, table: pa.Table, ep_idx: np.ndarray, infos: list[EpisodeInfo]) -> None:
        """DatasetError naming the episode and the feature if an episode's frames no longer match the
        checksums written with them; every feature is checked, whichever columns were asked for."""
        checked = [e for e in infos if e.checksums is not None]
        if not checked:
            return
        in_order = bool(np.all(np.diff(ep_idx) >= 0))  # as the writer writes them: one slice per episode
        for e in checked:  # only the episode's rows are converted: reading one episode costs one episode
            if in_order:
                a, b = np.searchsorted(ep_idx, [e.index, e.index + 1])
                rows = table.slice(int(a), int(b - a))
            else:
                rows = table.filter(pa.array(ep_idx == e.index))
            bad = first_mismatch(e.checksums or {}, {f.name: _column(rows, f.name) for f in FEATURES})
            if bad is not None:
                raise DatasetError(self.root / rel, f"episode {e.index}: the frame data of {bad} does not match the "
                                                    "checksum written with it (changed on disk since it was "
                                                    "recorded); set the episode aside with `autoop data quarantine "
                                                    f"--data {self.root} --episode {e.index} --why ...` to use the rest")
            self.verified.add(e.index)

    def episode(self, i: int) -> Episode:
        """Load episode ``i`` with every value as it was written."""
        if not 0 <= i < len(self.episodes):
            raise DatasetError(self.root, f"episode {i} out of range (dataset has {len(self.episodes)})")
        e = self.episodes[i]
        cols = self.columns([f.name for f in FEATURES], episode=i)
        where = self.root / e.data_path
        n = cols["frame_index"].shape[0]
        if n != e.length:
            raise DatasetError(where, f"episode {i} has {n} rows, meta/episodes says {e.length}")
        if not np.array_equal(cols["frame_index"], np.arange(n)):
            raise DatasetError(where, f"episode {i}: frame_index is not 0..{n - 1} in order")
        if not np.array_equal(cols["index"], np.arange(e.from_index, e.to_index)):
            raise DatasetError(where, f"episode {i}: index is not {e.from_index}..{e.to_index - 1}")
        try:
            commands = CommandBatch(cols["capture_time"], cols["action.axes"], cols["action.mode"],
                                    cols["action.behavior"])
            return Episode(e.meta, cols["observation.human_pose"], cols["observation.robot_pose"],
                           cols["observation.human_tracked"], commands, fps=self.fps)
        except InterfaceError as err:
            raise DatasetError(where, f"episode {i}: {err}") from None


def _column(table: pa.Table, name: str) -> np.ndarray:
    feat = FEATURES_BY_NAME[name]
    col = table.column(name).combine_chunks()
    if feat.shape[0] > 1:
        flat = col.flatten().to_numpy(zero_copy_only=False)
        return flat.astype(feat.numpy_dtype, copy=False).reshape(-1, feat.shape[0])
    return col.to_numpy(zero_copy_only=False).astype(feat.numpy_dtype, copy=False)


def _read_json(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise DatasetError(path, "missing") from None
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as e:
        raise DatasetError(path, f"corrupt JSON ({e})") from None
    if not isinstance(obj, dict):
        raise DatasetError(path, "expected a JSON object")
    return obj


def _read_info(root: Path) -> dict[str, Any]:
    path = root / "meta" / "info.json"
    info = _read_json(path)
    if info.get("codebase_version") != CODEBASE_VERSION:
        raise DatasetError(path, f"codebase_version {info.get('codebase_version')!r}, expected {CODEBASE_VERSION!r}")
    if info.get("fps") != CONTROL_HZ:
        raise DatasetError(path, f"fps {info.get('fps')!r}, AutoOp datasets are at {CONTROL_HZ}")
    feats = info.get("features")
    if not isinstance(feats, dict):
        raise DatasetError(path, "no features")
    for f in FEATURES:
        got = feats.get(f.name)
        if got is None:
            raise DatasetError(path, f"feature {f.name!r} missing")
        if got.get("dtype") != f.dtype or list(got.get("shape", [])) != list(f.shape):
            raise DatasetError(path, f"feature {f.name!r} is {got.get('dtype')} {got.get('shape')}, "
                                     f"expected {f.dtype} {list(f.shape)}")
    for key in ("total_episodes", "total_frames"):
        if not isinstance(info.get(key), int) or info[key] < 0:
            raise DatasetError(path, f"{key} must be a non-negative integer, got {info.get(key)!r}")
    return info


def _check_autoop_meta(root: Path) -> None:
    path = root / "meta" / "autoop.json"
    meta = _read_json(path)
    version = meta.get("schema_version")
    if version != SCHEMA_VERSION:
        raise DatasetError(path, f"recorded with interface schema version {version!r}; this AutoOp "
                                 f"reads version {SCHEMA_VERSION}")


def _read_quarantine(root: Path, total: int) -> list[dict[str, Any]]:
    """The events of ``meta/quarantine.json`` (none when absent), each checked: it is a source of truth (a
    damaged one would silently put poisoned episodes back into training), so a bad one is refused."""
    path = root / QUARANTINE_PATH
    if not path.exists():
        return []
    doc = _read_json(path)
    events = doc.get("events")
    if not isinstance(events, list):
        raise DatasetError(path, "expected an object with a list 'events'")
    held: set[int] = set()
    for k, ev in enumerate(events):
        if not isinstance(ev, dict):
            raise DatasetError(path, f"event {k}: expected an object, got {ev!r}")
        ep, action, why = ev.get("episode"), ev.get("action"), ev.get("why")
        if isinstance(ep, bool) or not isinstance(ep, int) or not 0 <= ep < total:
            raise DatasetError(path, f"event {k}: episode {ep!r} is not one of the dataset's episodes 0..{total - 1}")
        if action not in _QUARANTINE_ACTIONS:
            raise DatasetError(path, f"event {k}: action {action!r}, expected one of {', '.join(_QUARANTINE_ACTIONS)}")
        if not isinstance(why, str):
            raise DatasetError(path, f"event {k}: 'why' must be a string, got {why!r}")
        if (action == "quarantine") == (ep in held):
            raise DatasetError(path, f"event {k}: {action} of episode {ep}, which is "
                                     f"{'already' if ep in held else 'not'} in quarantine")
        (held.add if action == "quarantine" else held.discard)(ep)
    return events


def _quarantine_state(events: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """Episode -> its quarantine event, for the episodes the log leaves in quarantine."""
    state: dict[int, dict[str, Any]] = {}
    for ev in events:
        if ev["action"] == "quarantine":
            state[ev["episode"]] = ev
        else:
            state.pop(ev["episode"], None)
    return dict(sorted(state.items()))


def nonfinite_stats(stats: dict[str, dict[str, list[float]]]) -> str | None:
    """The first non-finite entry of per-feature stats, as ``feature stat[dim] = value`` (None: all finite)."""
    for feat, per in stats.items():
        for stat, values in per.items():
            for d, v in enumerate(values):
                if not math.isfinite(v):
                    return f"{feat} {stat}[{d}] = {v}"
    return None


def _episode_files(root: Path) -> list[Path]:
    return sorted((root / "meta" / "episodes").glob("chunk-*/file-*.parquet"))


def _read_episodes(root: Path, info: dict[str, Any]) -> tuple[list[EpisodeInfo], list[str]]:
    total = info["total_episodes"]
    episodes: list[EpisodeInfo] = []
    uncommitted: list[str] = []
    for path in _episode_files(root):
        try:
            table = pq.read_table(path)
        except (pa.ArrowException, OSError) as e:
            raise DatasetError(path, f"corrupt parquet file ({e})") from None
        rows = table.to_pylist()
        if rows and all(r["episode_index"] >= total for r in rows):
            uncommitted.append(str(path.relative_to(root)))
            continue
        for r in rows:
            if r["episode_index"] >= total:
                continue
            try:
                episodes.append(_episode_info(r))
            except (KeyError, TypeError, ValueError, InterfaceError) as e:
                raise DatasetError(path, f"bad episode row {r.get('episode_index')!r}: {e}") from None
    episodes.sort(key=lambda e: e.index)
    if [e.index for e in episodes] != list(range(total)):
        raise DatasetError(root / "meta", f"meta/episodes lists episodes {[e.index for e in episodes][:10]}..., "
                                          f"info.json says 0..{total - 1}")
    frames = sum(e.length for e in episodes)
    if frames != info["total_frames"]:
        raise DatasetError(root / "meta" / "info.json", f"total_frames {info['total_frames']} but episodes sum to {frames}")
    referenced = {e.data_path for e in episodes}
    for p in sorted((root / "data").glob("chunk-*/file-*.parquet")):
        rel = str(p.relative_to(root))
        if rel not in referenced:
            uncommitted.append(rel)
    return episodes, uncommitted


def _episode_info(r: dict[str, Any]) -> EpisodeInfo:
    stats: dict[str, dict[str, list[float]]] = {}
    checksums: dict[str, str] = {}
    for key, value in r.items():
        if key.startswith("stats/"):
            _, feat, stat = key.split("/", 2)
            stats.setdefault(feat, {})[stat] = value
        elif key.startswith(CHECKSUM_PREFIX) and value is not None:
            checksums[key[len(CHECKSUM_PREFIX):]] = str(value)
    meta = EpisodeMeta(
        mood=r["mood"],
        embodiment=r["embodiment"],
        operator=r["operator"],
        participant=r["participant"],
        source=r["source"],
        schema_version=int(r["schema_version"]),
        seed=r["seed"],
        extra=json.loads(r["extra"]),
    )
    return EpisodeInfo(
        index=int(r["episode_index"]),
        length=int(r["length"]),
        meta=meta,
        data_chunk=int(r["data/chunk_index"]),
        data_file=int(r["data/file_index"]),
        from_index=int(r["dataset_from_index"]),
        to_index=int(r["dataset_to_index"]),
        episodes_chunk=int(r["meta/episodes/chunk_index"]),
        episodes_file=int(r["meta/episodes/file_index"]),
        stats=stats,
        checksums=checksums or None,
    )


# --------------------------------------------------------------------------------------------- writing


def _lock(root: Path) -> int:
    fd = os.open(root / "meta" / ".write.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise DatasetError(root, "another writer holds this dataset (meta/.write.lock)") from None
    return fd


def _unlock(fd: int) -> None:
    fcntl.flock(fd, fcntl.LOCK_UN)
    os.close(fd)


@contextmanager
def _locked(root: Path) -> Iterator[None]:
    fd = _lock(root)
    try:
        yield
    finally:
        _unlock(fd)


class DatasetWriter:
    """Appends episodes to a dataset (created if absent). Use as a context manager.

    ``add`` buffers a finished episode; ``flush`` (also on close, and when the buffer nears the data-file
    size) writes the buffered episodes to new files and commits them. Episodes added before an
    exception inside the ``with`` block are still written: nothing recorded is lost.
    """

    def __init__(self, root: str | Path, robot_type: str | None = None,
                 data_files_size_mb: int = DATA_FILES_SIZE_MB) -> None:
        self.root = Path(root)
        self.data_files_size_mb = data_files_size_mb
        self._buffer: list[Episode] = []
        self._lock_fd: int | None = None
        if self.root.exists() and not self.root.is_dir():
            raise DatasetError(self.root, "exists and is not a directory")
        if self.root.is_dir() and any(self.root.iterdir()) and not (self.root / "meta" / "info.json").exists():
            raise DatasetError(self.root, "directory is not empty and holds no dataset (no meta/info.json); "
                                          "refusing to write into it")
        (self.root / "meta").mkdir(parents=True, exist_ok=True)
        self._lock()
        try:
            if (self.root / "meta" / "info.json").exists():
                ds = Dataset.open(self.root)
                self._episodes = list(ds.episodes)
                self._quarantine = set(ds.quarantine)
                self._robot_type = ds.info.get("robot_type", "unknown")
                for rel in ds.uncommitted:  # left by an interrupted append: never counted, safe to remove
                    (self.root / rel).unlink(missing_ok=True)
                if ds.uncommitted:  # its stats.json may count them: rewrite the aggregates
                    self._commit()
            else:
                self._episodes = []
                self._quarantine = set()
                self._robot_type = robot_type or "unknown"
                self._commit()  # an empty, valid dataset
        except BaseException:
            self._unlock()
            raise

    def _lock(self) -> None:
        self._lock_fd = _lock(self.root)

    def _unlock(self) -> None:
        if self._lock_fd is not None:
            _unlock(self._lock_fd)
            self._lock_fd = None

    @property
    def committed(self) -> list[EpisodeInfo]:
        """The episodes committed so far (what the dataset held when the writer opened it, plus flushes)."""
        return list(self._episodes)

    @property
    def num_episodes(self) -> int:
        """Episodes committed plus buffered."""
        return len(self._episodes) + len(self._buffer)

    def add(self, episode: Episode) -> int:
        """Buffer ``episode``; returns the episode index it will have."""
        if not isinstance(episode, Episode):
            raise TypeError(f"expected an Episode, got {type(episode).__name__}")
        if self._lock_fd is None:
            raise DatasetError(self.root, "writer is closed")
        self._buffer.append(episode)
        frames = sum(len(e) for e in self._buffer)
        if frames * _BYTES_PER_FRAME >= self.data_files_size_mb * 1_000_000:
            self.flush()
        return self.num_episodes - 1

    def flush(self) -> None:
        """Write buffered episodes to one new data file and one new episodes file, then commit."""
        if not self._buffer:
            return
        if self._episodes:
            last = self._episodes[-1]
            data_slot = _next_slot(last.data_chunk, last.data_file)
            ep_slot = _next_slot(last.episodes_chunk, last.episodes_file)
        else:
            data_slot = ep_slot = (0, 0)
        first_index = self._episodes[-1].to_index if self._episodes else 0
        first_episode = len(self._episodes)
        tables, rows = [], []
        start = first_index
        for k, ep in enumerate(self._buffer):
            table, stats, checksums = _episode_table(ep, first_episode + k, start)
            tables.append(table)
            rows.append(dict(
                episode_index=first_episode + k, length=len(ep), data_chunk=data_slot[0], data_file=data_slot[1],
                from_index=start, to_index=start + len(ep), episodes_chunk=ep_slot[0], episodes_file=ep_slot[1],
                stats=stats, meta=ep.meta, checksums=checksums,
            ))
            start += len(ep)
        for r, ep in zip(rows, self._buffer):  # before any file is written (issue 21)
            if (what := nonfinite_stats(r["stats"])) is not None:
                self._buffer.clear()
                raise DatasetError(self.root, f"refusing to write episode {r['episode_index']} (source "
                                              f"{ep.meta.source}): its statistics are not finite ({what}); "
                                              "nothing of this append was written")
        self._check_committed_stats()
        data_path = self.root / DATA_PATH.format(chunk_index=data_slot[0], file_index=data_slot[1])
        with atomic_path(data_path) as tmp:
            pq.write_table(pa.concat_tables(tables), tmp)
        infos = [EpisodeInfo(r["episode_index"], r["length"], r["meta"], r["data_chunk"], r["data_file"],
                             r["from_index"], r["to_index"], r["episodes_chunk"], r["episodes_file"], r["stats"],
                             r["checksums"])
                 for r in rows]
        ep_path = self.root / EPISODES_PATH.format(chunk_index=ep_slot[0], file_index=ep_slot[1])
        with atomic_path(ep_path) as tmp:
            pq.write_table(_episodes_table(infos), tmp)
        if self._robot_type == "unknown" and not self._episodes:
            self._robot_type = self._buffer[0].meta.embodiment
        self._episodes.extend(infos)
        self._buffer.clear()
        self._commit()

    def _check_committed_stats(self) -> None:
        """DatasetError if a committed episode outside quarantine has non-finite statistics (a dataset
        poisoned before issue 21's checks): ``stats.json`` would not be finite."""
        bad = [(e.index, what) for e in self._episodes
               if e.index not in self._quarantine and (what := nonfinite_stats(e.stats)) is not None]
        if bad:
            listed = ", ".join(str(i) for i, _ in bad[:10]) + (", ..." if len(bad) > 10 else "")
            raise DatasetError(self.root, f"episode(s) {listed} have non-finite statistics (episode {bad[0][0]}: "
                                          f"{bad[0][1]}); refusing to write; set them aside first with "
                                          f"`autoop data quarantine --data {self.root} --episode {bad[0][0]} "
                                          "--why ...`")

    def _commit(self) -> None:
        self._check_committed_stats()
        meta = self.root / "meta"
        write_json(meta / "autoop.json", {
            "schema_version": SCHEMA_VERSION,
            "autoop_version": __version__,
            "interface": schema_dict(),
        })
        _write_tasks(meta / "tasks.parquet")
        write_json(meta / "stats.json", _dataset_stats([e for e in self._episodes if e.index not in self._quarantine]))
        total = len(self._episodes)
        embodiments = sorted({e.meta.embodiment for e in self._episodes})
        write_json(meta / "info.json", {
            "codebase_version": CODEBASE_VERSION,
            "robot_type": embodiments[0] if len(embodiments) == 1 else (self._robot_type if not embodiments else "mixed"),
            "total_episodes": total,
            "total_frames": sum(e.length for e in self._episodes),
            "total_tasks": len(MOODS),
            "chunks_size": CHUNKS_SIZE,
            "data_files_size_in_mb": self.data_files_size_mb,
            "video_files_size_in_mb": 500,
            "fps": CONTROL_HZ,
            "splits": {"train": f"0:{total}"},
            "data_path": DATA_PATH,
            "video_path": None,
            "features": {f.name: f.info() for f in FEATURES},
        })

    def close(self) -> None:
        if self._lock_fd is None:
            return
        try:
            self.flush()
        finally:
            self._unlock()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def set_quarantine(root: str | Path, episode: int, quarantined: bool, why: str) -> dict[str, Any]:
    """Put episode ``episode`` of the dataset at ``root`` in quarantine (``quarantined``) or release it,
    with the reason ``why``; returns the event appended to ``meta/quarantine.json``.

    Under the writer's lock; no episode, data or episodes file is touched: the event is appended to the
    log (written atomically) and ``stats.json``, a derived aggregate, is rewritten over the episodes left
    usable when they are all finite (else left as it was until the last poisoned episode is set aside).
    """
    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise DatasetError(root, "holds no dataset (no meta/info.json)")
    if not why.strip():
        raise DatasetError(root, "say why (--why TEXT): the reason is kept with the event")
    with _locked(root):
        ds = Dataset.open(root)
        if isinstance(episode, bool) or not isinstance(episode, int) or not 0 <= episode < len(ds):
            raise DatasetError(root, f"episode {episode!r} out of range (dataset has {len(ds)} episodes"
                                     + (f", 0..{len(ds) - 1})" if len(ds) else ")"))
        held = ds.quarantine.get(episode)
        if quarantined and held is not None:
            raise DatasetError(root, f"episode {episode} is already in quarantine (since {held['time']}: "
                                     f"{held['why']})")
        if not quarantined and held is None:
            raise DatasetError(root, f"episode {episode} is not in quarantine")
        event = {"episode": episode, "action": "quarantine" if quarantined else "release", "why": why.strip(),
                 "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "autoop_version": __version__}
        events = [*ds.quarantine_log, event]
        write_json(root / QUARANTINE_PATH, {"events": events})
        held_now = _quarantine_state(events)
        usable = [e for e in ds.episodes if e.index not in held_now]
        if all(nonfinite_stats(e.stats) is None for e in usable):
            write_json(root / "meta" / "stats.json", _dataset_stats(usable))
    return event


def append_episodes(root: str | Path, episodes: Iterable[Episode]) -> list[int]:
    """Append episodes to the dataset at ``root`` (created if absent); returns their indices."""
    with DatasetWriter(root) as w:
        return [w.add(e) for e in episodes]


def _episode_table(ep: Episode, episode_index: int,
                   first_index: int) -> tuple[pa.Table, dict[str, Any], dict[str, str]]:
    n = len(ep)
    from interface import mood_index

    cols: dict[str, np.ndarray] = {
        "timestamp": (np.arange(n) / ep.fps).astype(np.float32),
        "frame_index": np.arange(n, dtype=np.int64),
        "episode_index": np.full(n, episode_index, dtype=np.int64),
        "index": np.arange(first_index, first_index + n, dtype=np.int64),
        "task_index": np.full(n, mood_index(ep.meta.mood), dtype=np.int64),
        "observation.human_pose": ep.human_pose,
        "observation.robot_pose": ep.robot_pose,
        "observation.human_tracked": ep.human_tracked,
        "action.axes": ep.commands.axes,
        "action.mode": ep.commands.mode.astype(np.int64),
        "action.behavior": ep.commands.behavior.astype(np.int64),
        "capture_time": ep.commands.t,
    }
    arrays = []
    checksums = episode_checksums(cols)
    for f in FEATURES:
        v = np.ascontiguousarray(cols[f.name], dtype=f.numpy_dtype)
        if f.shape[0] > 1:
            arrays.append(pa.FixedSizeListArray.from_arrays(pa.array(v.reshape(-1)), f.shape[0]))
        else:
            arrays.append(pa.array(v))
    with np.errstate(invalid="ignore", over="ignore"):  # a non-finite value is reported by the caller
        stats = {f.name: feature_stats(cols[f.name].reshape(n, -1)) for f in FEATURES}
    return pa.Table.from_arrays(arrays, schema=arrow_schema()), stats, checksums


def _episodes_table(infos: list[EpisodeInfo]) -> pa.Table:
    data: dict[str, list[Any]] = {
        "episode_index": [e.index for e in infos],
        "tasks": [[e.meta.mood] for e in infos],
        "length": [e.length for e in infos],
        "data/chunk_index": [e.data_chunk for e in infos],
        "data/file_index": [e.data_file for e in infos],
        "dataset_from_index": [e.from_index for e in infos],
        "dataset_to_index": [e.to_index for e in infos],
    }
    for f in FEATURES:
        for stat in infos[0].stats[f.name]:
            data[f"stats/{f.name}/{stat}"] = [e.stats[f.name][stat] for e in infos]
    if all(e.checksums is not None for e in infos):
        for f in FEATURES:
            data[CHECKSUM_PREFIX + f.name] = [(e.checksums or {})[f.name] for e in infos]
    data["meta/episodes/chunk_index"] = [e.episodes_chunk for e in infos]
    data["meta/episodes/file_index"] = [e.episodes_file for e in infos]
    for key in _META_COLUMNS:
        data[key] = [getattr(e.meta, key) for e in infos]
    data["schema_version"] = [e.meta.schema_version for e in infos]
    data["seed"] = pa.array([e.meta.seed for e in infos], type=pa.int64())
    data["extra"] = [json.dumps(dict(e.meta.extra), sort_keys=True) for e in infos]
    return pa.table(data)


def _dataset_stats(episodes: list[EpisodeInfo]) -> dict[str, Any]:
    if not episodes:
        return {}
    return {f.name: aggregate_stats([e.stats[f.name] for e in episodes]) for f in FEATURES}


def _write_tasks(path: Path) -> None:
    """``meta/tasks.parquet`` with ``task`` marked as the pandas index, as LeRobot reads it."""
    table = pa.table({"task": list(MOODS), "task_index": np.arange(len(MOODS), dtype=np.int64)})
    pandas_meta = {
        "index_columns": ["task"],
        "column_indexes": [{"name": None, "field_name": None, "pandas_type": "unicode", "numpy_type": "object",
                            "metadata": {"encoding": "UTF-8"}}],
        "columns": [
            {"name": "task", "field_name": "task", "pandas_type": "unicode", "numpy_type": "object", "metadata": None},
            {"name": "task_index", "field_name": "task_index", "pandas_type": "int64", "numpy_type": "int64",
             "metadata": None},
        ],
        "creator": {"library": "pyarrow", "version": pa.__version__},
        "pandas_version": "2.2.0",
    }
    table = table.replace_schema_metadata({b"pandas": json.dumps(pandas_meta).encode()})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)


__all__ = ["AUTOOP_FEATURES", "Dataset", "DatasetWriter", "EpisodeInfo", "append_episodes", "set_quarantine"]
