"""The dataset store: exact round trips, the LeRobotDataset v3.0 layout, appends, crash safety, refusals."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from autoop.data import store
from autoop.data.episode import Episode
from autoop.data.store import Dataset, DatasetWriter, append_episodes
from autoop.errors import DatasetError
from factories import make_episode
from interface import MOODS, SCHEMA_VERSION
from interface.behaviors import behavior
from interface.modes import MODES

WALK, STAND = MODES.index("walk"), MODES.index("stand")
NOD, DANCE = behavior("nod").id, behavior("dance").id
STAT_KEYS = ("min", "max", "mean", "std", "count", "q01", "q10", "q50", "q90", "q99")
DEFAULT_COLUMNS = {  # LeRobot's five default columns and their types (from the v3 notes)
    "timestamp": ("float32", pa.float32()),
    "frame_index": ("int64", pa.int64()),
    "episode_index": ("int64", pa.int64()),
    "index": ("int64", pa.int64()),
    "task_index": ("int64", pa.int64()),
}
DATA0 = "data/chunk-000/file-000.parquet"
DATA1 = "data/chunk-000/file-001.parquet"
EPS0 = "meta/episodes/chunk-000/file-000.parquet"
EPS1 = "meta/episodes/chunk-000/file-001.parquet"


def some_episodes(first_seed: int = 0, count: int = 3) -> list[Episode]:
    eps = []
    for k in range(count):
        s = first_seed + k
        kw = {"seed": None, "extra": {}} if k == 1 else {}
        eps.append(make_episode(s, n=40 + 17 * k, mood=MOODS[s % len(MOODS)], start=5.0 * s, **kw))
    return eps


def _columns(ep: Episode, episode_index: int, first_index: int) -> dict[str, np.ndarray]:
    """What each column of ``ep`` must hold, computed independently of the store."""
    n = len(ep)
    return {
        "timestamp": (np.arange(n, dtype=np.int64) / 50).astype(np.float32),
        "frame_index": np.arange(n),
        "episode_index": np.full(n, episode_index),
        "index": np.arange(first_index, first_index + n),
        "task_index": np.full(n, MOODS.index(ep.meta.mood)),
        "observation.human_pose": ep.human_pose,
        "observation.robot_pose": ep.robot_pose,
        "observation.human_tracked": ep.human_tracked,
        "action.axes": ep.commands.axes,
        "action.mode": ep.commands.mode.astype(np.int64),
        "action.behavior": ep.commands.behavior.astype(np.int64),
        "capture_time": ep.commands.t,
    }


def _all_columns(eps: list[Episode]) -> dict[str, np.ndarray]:
    parts, start = [], 0
    for i, ep in enumerate(eps):
        parts.append(_columns(ep, i, start))
        start += len(ep)
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def _as_2d(x: np.ndarray) -> np.ndarray:
    x = np.asarray(x, dtype=np.float64)
    return x.reshape(x.shape[0], -1)


def _np_col(table: pa.Table, name: str) -> np.ndarray:
    col = table.column(name).combine_chunks()
    if pa.types.is_fixed_size_list(col.type):
        return col.flatten().to_numpy(zero_copy_only=False).reshape(len(col), col.type.list_size)
    return col.to_numpy(zero_copy_only=False)


def _info(root: Path) -> dict:
    return json.loads((root / "meta" / "info.json").read_text())


@pytest.fixture
def written(tmp_path):
    root = tmp_path / "ds"
    eps = some_episodes(0, 3)
    assert append_episodes(root, eps) == [0, 1, 2]
    return root, eps


# ------------------------------------------------------------------------------------------ round trip


def test_round_trip_exact(written):
    root, eps = written
    ds = Dataset.open(root)
    assert len(ds) == 3
    assert ds.fps == 50
    assert ds.total_frames == sum(len(e) for e in eps)
    assert ds.uncommitted == []
    for i, ep in enumerate(eps):
        got = ds.episode(i)
        assert got == ep, f"episode {i} differs"
        np.testing.assert_array_equal(got.human_pose, ep.human_pose)
        np.testing.assert_array_equal(got.robot_pose, ep.robot_pose)
        np.testing.assert_array_equal(got.commands.t, ep.commands.t)
        np.testing.assert_array_equal(got.commands.axes, ep.commands.axes)
        assert got.meta == ep.meta
        assert got.meta.to_dict() == ep.meta.to_dict()
    assert ds.episode(1).meta.seed is None and ds.episode(1).meta.extra == {}
    assert ds.episode(0).meta.seed == 0
    assert ds.episode(0).meta.extra == {"seed_note": 0, "nested": {"k": [1, 2.5, "x"]}}
    assert list(ds) == eps
    # episode infos
    assert [e.index for e in ds.episodes] == [0, 1, 2]
    assert [e.length for e in ds.episodes] == [len(e) for e in eps]
    assert [e.meta for e in ds.episodes] == [e.meta for e in eps]


def test_round_trip_with_writer_and_many_files(tmp_path):
    """data_files_size_mb=0 flushes on every add: one data file per episode; reads stay exact."""
    root = tmp_path / "ds"
    eps = some_episodes(10, 4)
    with DatasetWriter(root, data_files_size_mb=0) as w:
        for k, ep in enumerate(eps):
            assert w.add(ep) == k
            assert w.num_episodes == k + 1
    files = sorted(str(p.relative_to(root)) for p in (root / "data").rglob("*.parquet"))
    assert files == [f"data/chunk-000/file-{k:03d}.parquet" for k in range(4)]
    ds = Dataset.open(root)
    assert list(ds) == eps
    assert [e.data_path for e in ds.episodes] == files
    # index is the global row number across data files in path order
    index = np.concatenate([_np_col(pq.read_table(root / f), "index") for f in files])
    np.testing.assert_array_equal(index, np.arange(sum(len(e) for e in eps)))


def test_columns_api(written):
    root, eps = written
    ds = Dataset.open(root)
    expect = _all_columns(eps)
    got = ds.columns(["action.axes", "index", "observation.human_tracked"])
    np.testing.assert_array_equal(got["action.axes"], expect["action.axes"])
    np.testing.assert_array_equal(got["index"], expect["index"])
    np.testing.assert_array_equal(got["observation.human_tracked"], expect["observation.human_tracked"])
    one = ds.columns(["capture_time"], episode=2)
    np.testing.assert_array_equal(one["capture_time"], eps[2].commands.t)
    with pytest.raises(DatasetError, match="unknown feature"):
        ds.columns(["observation.nope"])
    with pytest.raises(DatasetError, match="out of range"):
        ds.episode(3)


def test_empty_dataset(tmp_path):
    root = tmp_path / "ds"
    DatasetWriter(root).close()
    ds = Dataset.open(root)
    assert len(ds) == 0 and ds.total_frames == 0 and ds.uncommitted == []
    info = _info(root)
    assert info["total_episodes"] == 0 and info["total_frames"] == 0
    # an empty dataset can be appended to
    eps = some_episodes(0, 2)
    append_episodes(root, eps)
    assert list(Dataset.open(root)) == eps
    assert (root / DATA0).exists()


# ------------------------------------------------------------------------------------------ v3 layout


def test_layout_paths(written):
    root, _ = written
    files = sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and ".write.lock" not in p.name)
    assert files == sorted([DATA0, EPS0, "meta/info.json", "meta/stats.json", "meta/tasks.parquet",
                            "meta/autoop.json"])
    assert not (root / "videos").exists()


def test_info_json(written):
    root, eps = written
    info = _info(root)
    assert info["codebase_version"] == "v3.0"
    assert info["fps"] == 50 and type(info["fps"]) is int
    assert info["total_episodes"] == 3
    assert info["total_frames"] == sum(len(e) for e in eps)
    assert info["total_tasks"] == len(pd.read_parquet(root / "meta" / "tasks.parquet")) == len(MOODS)
    assert info["total_tasks"] >= 1
    assert info["chunks_size"] == 1000
    assert info["data_path"] == "data/chunk-{chunk_index:03d}/file-{file_index:03d}.parquet"
    assert info["video_path"] is None
    assert info["splits"] == {"train": "0:3"}
    assert info["robot_type"] == "sim-dog"
    for key in ("data_files_size_in_mb", "video_files_size_in_mb"):
        assert isinstance(info[key], int)
    feats = info["features"]
    for name, (dtype, _) in DEFAULT_COLUMNS.items():
        assert feats[name]["dtype"] == dtype
        assert feats[name]["shape"] == [1]
    for name, f in feats.items():
        assert "/" not in name
        assert isinstance(f["shape"], list)
        assert set(f) >= {"dtype", "shape", "names"}


def test_every_column_declared_with_its_type(written):
    root, _ = written
    feats = _info(root)["features"]
    table = pq.read_table(root / DATA0)
    assert set(table.column_names) == set(feats)
    base = {"float32": pa.float32(), "float64": pa.float64(), "int64": pa.int64(), "bool": pa.bool_()}
    for field in table.schema:
        f = feats[field.name]
        if f["shape"] == [1]:
            assert field.type == base[f["dtype"]], field.name
        else:
            assert field.type == pa.list_(base[f["dtype"]], f["shape"][0]), field.name
        if f["names"] is not None and f["shape"] != [1]:
            assert len(f["names"]) == f["shape"][0], field.name
    for name, (_, typ) in DEFAULT_COLUMNS.items():
        assert table.schema.field(name).type == typ


def test_data_columns_hold_the_values(written):
    root, eps = written
    table = pq.read_table(root / DATA0)
    expect = _all_columns(eps)
    assert table.num_rows == sum(len(e) for e in eps)
    for name, values in expect.items():
        np.testing.assert_array_equal(_np_col(table, name), values, err_msg=name)
    # timestamp is frame_index / fps as float32, not the capture time
    ts = _np_col(table, "timestamp")
    assert ts.dtype == np.float32
    np.testing.assert_array_equal(ts, (_np_col(table, "frame_index") / 50).astype(np.float32))
    # the same through pandas, as LeRobot's loaders see it
    df = pd.read_parquet(root / DATA0)
    np.testing.assert_array_equal(df["index"].to_numpy(), np.arange(len(df)))


def test_episodes_meta(written):
    root, eps = written
    table = pq.read_table(root / EPS0)
    rows = table.to_pylist()
    assert [r["episode_index"] for r in rows] == [0, 1, 2]
    start = 0
    for i, (r, ep) in enumerate(zip(rows, eps)):
        assert r["tasks"] == [ep.meta.mood]
        assert r["length"] == len(ep)
        assert r["data/chunk_index"] == 0 and r["data/file_index"] == 0
        assert r["meta/episodes/chunk_index"] == 0 and r["meta/episodes/file_index"] == 0
        assert (r["dataset_from_index"], r["dataset_to_index"]) == (start, start + len(ep))
        start += len(ep)
        cols = _columns(ep, i, r["dataset_from_index"])
        for name, values in cols.items():
            x = _as_2d(values)
            for stat in STAT_KEYS:
                assert f"stats/{name}/{stat}" in r, f"stats/{name}/{stat}"
            np.testing.assert_array_equal(r[f"stats/{name}/min"], x.min(axis=0))
            np.testing.assert_array_equal(r[f"stats/{name}/max"], x.max(axis=0))
            np.testing.assert_allclose(r[f"stats/{name}/mean"], x.mean(axis=0), rtol=1e-12, atol=1e-12)
            np.testing.assert_allclose(r[f"stats/{name}/std"], x.std(axis=0), rtol=1e-12, atol=1e-12)
            assert r[f"stats/{name}/count"] == [len(ep)]
            for stat, q in (("q01", 0.01), ("q50", 0.5), ("q99", 0.99)):
                np.testing.assert_allclose(r[f"stats/{name}/{stat}"], np.quantile(x, q, axis=0), rtol=1e-12, atol=1e-12)
    assert start == _info(root)["total_frames"]
    # the rows of each episode in the data file lie in its half-open range of global index
    data = pq.read_table(root / DATA0)
    ep_idx, index = _np_col(data, "episode_index"), _np_col(data, "index")
    for r in rows:
        sel = index[ep_idx == r["episode_index"]]
        np.testing.assert_array_equal(sel, np.arange(r["dataset_from_index"], r["dataset_to_index"]))


def test_tasks_parquet_read_with_pandas(written):
    root, _ = written
    df = pd.read_parquet(root / "meta" / "tasks.parquet")
    assert df.index.name == "task"
    assert list(df.index) == list(MOODS)
    assert list(df.columns) == ["task_index"]
    np.testing.assert_array_equal(df["task_index"].to_numpy(), np.arange(len(MOODS)))
    assert df.loc["sad", "task_index"] == MOODS.index("sad")
    # data task_index agrees with the mood of each episode
    eps_df = pd.read_parquet(root / EPS0)
    data = pd.read_parquet(root / DATA0)
    for _, r in eps_df.iterrows():
        rows = data[data["episode_index"] == r["episode_index"]]
        assert set(rows["task_index"]) == {df.loc[r["tasks"][0], "task_index"]}


def test_stats_json(tmp_path):
    root = tmp_path / "ds"
    eps = some_episodes(20, 3)
    append_episodes(root, eps[:2])
    append_episodes(root, eps[2:])  # stats aggregated across two appends
    stats = json.loads((root / "meta" / "stats.json").read_text())
    assert Dataset.open(root).stats() == stats
    expect = _all_columns(eps)
    assert set(stats) == set(_info(root)["features"])
    for name, values in expect.items():
        x = _as_2d(values)
        s = stats[name]
        assert set(s) == set(STAT_KEYS), name
        for key in STAT_KEYS:
            assert isinstance(s[key], list) and len(s[key]) == (1 if key == "count" else x.shape[1]), (name, key)
        assert s["count"] == [x.shape[0]]
        np.testing.assert_array_equal(s["min"], x.min(axis=0), err_msg=name)
        np.testing.assert_array_equal(s["max"], x.max(axis=0), err_msg=name)
        np.testing.assert_allclose(s["mean"], x.mean(axis=0), rtol=1e-10, atol=1e-10, err_msg=name)
        np.testing.assert_allclose(s["std"], x.std(axis=0), rtol=1e-10, atol=1e-10, err_msg=name)
        qs = np.array([s[k] for k in ("q01", "q10", "q50", "q90", "q99")])
        assert (np.diff(qs, axis=0) >= -1e-12).all(), name
        assert (qs >= np.array(s["min"]) - 1e-12).all() and (qs <= np.array(s["max"]) + 1e-12).all(), name
    # quantiles approximate the pooled ones where episodes share a distribution (the uniform axes)
    x = _as_2d(expect["action.axes"])
    for key, q in (("q10", 0.1), ("q50", 0.5), ("q90", 0.9)):
        np.testing.assert_allclose(stats["action.axes"][key], np.quantile(x, q, axis=0), atol=0.2)


# ------------------------------------------------------------------------------------------ appending


def _fingerprint(path: Path) -> tuple[bytes, int, int]:
    st = os.stat(path)
    return path.read_bytes(), st.st_ino, st.st_mtime_ns


def test_second_append_adds_files_and_leaves_old_ones_untouched(written):
    root, eps = written
    before = {rel: _fingerprint(root / rel) for rel in (DATA0, EPS0)}
    more = some_episodes(30, 2)
    assert append_episodes(root, more) == [3, 4]
    for rel, fp in before.items():
        assert _fingerprint(root / rel) == fp, f"{rel} was rewritten"
    assert (root / DATA1).exists() and (root / EPS1).exists()
    assert not (root / "data/chunk-000/file-002.parquet").exists()
    ds = Dataset.open(root)
    assert list(ds) == eps + more
    assert ds.uncommitted == []
    info = _info(root)
    assert info["total_episodes"] == 5
    assert info["total_frames"] == sum(len(e) for e in eps + more)
    assert info["splits"] == {"train": "0:5"}
    # the new episodes continue the global index and point to the new files
    rows = pq.read_table(root / EPS1).to_pylist()
    assert [r["episode_index"] for r in rows] == [3, 4]
    assert rows[0]["dataset_from_index"] == sum(len(e) for e in eps)
    assert [(r["data/file_index"], r["meta/episodes/file_index"]) for r in rows] == [(1, 1), (1, 1)]
    index = np.concatenate([_np_col(pq.read_table(root / f), "index") for f in (DATA0, DATA1)])
    np.testing.assert_array_equal(index, np.arange(info["total_frames"]))
    frame_index = _np_col(pq.read_table(root / DATA1), "frame_index")
    np.testing.assert_array_equal(frame_index, np.concatenate([np.arange(len(e)) for e in more]))


# ------------------------------------------------------------------------------------------ crash safety


def _fail_on_info_json(monkeypatch):
    real = store.write_json

    def write_json(path, obj):
        if Path(path).name == "info.json":
            raise OSError("simulated crash while committing info.json")
        real(path, obj)

    monkeypatch.setattr(store, "write_json", write_json)


def test_interrupted_append_is_ignored_then_cleaned(written, monkeypatch):
    root, eps = written
    more = some_episodes(40, 2)
    _fail_on_info_json(monkeypatch)
    with pytest.raises(OSError, match="simulated crash"):
        append_episodes(root, more)
    monkeypatch.undo()
    assert (root / DATA1).exists() and (root / EPS1).exists()  # the data went to disk, uncommitted
    ds = Dataset.open(root)
    assert len(ds) == 3 and ds.total_frames == sum(len(e) for e in eps)
    assert list(ds) == eps
    assert sorted(ds.uncommitted) == sorted([DATA1, EPS1])
    # a new writer removes the leftovers and appends cleanly into the same slots
    with DatasetWriter(root) as w:
        assert not (root / DATA1).exists() and not (root / EPS1).exists()
        assert w.num_episodes == 3
        w.add(more[1])
    ds = Dataset.open(root)
    assert ds.uncommitted == []
    assert list(ds) == eps + [more[1]]
    assert ds.episodes[3].data_path == DATA1
    stats = ds.stats()
    assert stats["index"]["count"] == [ds.total_frames]


def test_stats_stay_consistent_with_committed_episodes_after_a_crash(written, monkeypatch):
    """stats.json is written before info.json; after a crash in between it must not describe the
    uncommitted frames (neither as read back nor once a writer has cleaned up)."""
    root, eps = written
    committed_frames = sum(len(e) for e in eps)
    _fail_on_info_json(monkeypatch)
    with pytest.raises(OSError):
        append_episodes(root, some_episodes(50, 2))
    monkeypatch.undo()
    ds = Dataset.open(root)
    assert ds.stats()["index"]["count"] == [committed_frames]
    assert ds.stats()["index"]["max"] == [committed_frames - 1]
    DatasetWriter(root).close()  # cleans up, adds nothing
    on_disk = json.loads((root / "meta" / "stats.json").read_text())
    assert on_disk["index"]["count"] == [committed_frames]
    assert on_disk["index"]["max"] == [committed_frames - 1]


def test_crash_before_the_episodes_file(written, monkeypatch):
    root, eps = written

    def boom(infos):
        raise OSError("simulated crash before meta/episodes")

    monkeypatch.setattr(store, "_episodes_table", boom)
    with pytest.raises(OSError):
        append_episodes(root, some_episodes(60, 1))
    monkeypatch.undo()
    ds = Dataset.open(root)
    assert list(ds) == eps
    assert ds.uncommitted == [DATA1]
    assert not list((root / "meta" / "episodes" / "chunk-000").glob(".tmp-*"))
    extra = some_episodes(61, 1)
    append_episodes(root, extra)
    assert list(Dataset.open(root)) == eps + extra


def test_crash_on_first_ever_append(tmp_path, monkeypatch):
    root = tmp_path / "ds"
    DatasetWriter(root).close()
    _fail_on_info_json(monkeypatch)
    with pytest.raises(OSError):
        append_episodes(root, some_episodes(70, 2))
    monkeypatch.undo()
    ds = Dataset.open(root)
    assert len(ds) == 0
    assert sorted(ds.uncommitted) == sorted([DATA0, EPS0])
    eps = some_episodes(72, 2)
    append_episodes(root, eps)
    ds = Dataset.open(root)
    assert list(ds) == eps and ds.uncommitted == []


def test_exception_inside_with_block_still_writes_added_episodes(tmp_path):
    root = tmp_path / "ds"
    eps = some_episodes(80, 2)
    with pytest.raises(RuntimeError, match="operator quit"), DatasetWriter(root) as w:
        w.add(eps[0])
        w.add(eps[1])
        raise RuntimeError("operator quit")
    ds = Dataset.open(root)
    assert list(ds) == eps
    # and the lock was released
    with DatasetWriter(root) as w:
        assert w.num_episodes == 2


def test_closed_writer_refuses_add(tmp_path):
    w = DatasetWriter(tmp_path / "ds")
    w.close()
    w.close()  # idempotent
    with pytest.raises(DatasetError, match="closed"):
        w.add(some_episodes(0, 1)[0])
    with pytest.raises(TypeError):
        DatasetWriter(tmp_path / "ds2").add("not an episode")


# ------------------------------------------------------------------------------------------ refusals


def _assert_names(err: pytest.ExceptionInfo, path: Path) -> None:
    assert err.value.path == str(path)
    assert str(path) in str(err.value)


def test_missing_dir(tmp_path):
    with pytest.raises(DatasetError) as ei:
        Dataset.open(tmp_path / "nope")
    _assert_names(ei, tmp_path / "nope")


def test_dir_without_info_json(tmp_path):
    (tmp_path / "meta").mkdir()
    with pytest.raises(DatasetError) as ei:
        Dataset.open(tmp_path)
    _assert_names(ei, tmp_path / "meta" / "info.json")


def test_corrupt_info_json(written):
    root, _ = written
    path = root / "meta" / "info.json"
    text = path.read_text()
    path.write_text(text[: len(text) // 2])
    with pytest.raises(DatasetError) as ei:
        Dataset.open(root)
    _assert_names(ei, path)
    assert "JSON" in str(ei.value)
    # a writer refuses it too, and does not overwrite it
    with pytest.raises(DatasetError) as ei:
        DatasetWriter(root)
    _assert_names(ei, path)
    assert path.read_text() == text[: len(text) // 2]


@pytest.mark.parametrize("change,needle", [
    ({"codebase_version": "v2.1"}, "codebase_version"),
    ({"fps": 30}, "fps"),
    ({"total_frames": -1}, "total_frames"),
    ({"total_episodes": 7}, "info.json"),
    ({"total_frames": 1}, "total_frames"),
])
def test_inconsistent_info_json(written, change, needle):
    root, _ = written
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    info.update(change)
    path.write_text(json.dumps(info))
    with pytest.raises(DatasetError, match=needle):
        Dataset.open(root)


def test_feature_with_wrong_dtype_in_info(written):
    root, _ = written
    path = root / "meta" / "info.json"
    info = json.loads(path.read_text())
    info["features"]["timestamp"]["dtype"] = "float64"
    path.write_text(json.dumps(info))
    with pytest.raises(DatasetError, match="timestamp") as ei:
        Dataset.open(root)
    _assert_names(ei, path)


@pytest.mark.parametrize("damage", ["truncate", "garbage"])
def test_corrupt_data_parquet(written, damage):
    root, _ = written
    path = root / DATA0
    data = path.read_bytes()
    if damage == "truncate":
        path.write_bytes(data[: len(data) // 2])
    else:
        path.write_bytes(np.random.default_rng(0).bytes(len(data)))
    ds = Dataset.open(root)  # the metadata is intact
    with pytest.raises(DatasetError) as ei:
        ds.episode(0)
    _assert_names(ei, path)


def test_missing_data_file(written):
    root, _ = written
    (root / DATA0).unlink()
    ds = Dataset.open(root)
    with pytest.raises(DatasetError, match="missing") as ei:
        ds.episode(1)
    _assert_names(ei, root / DATA0)


def test_corrupt_episodes_parquet(written):
    root, _ = written
    path = root / EPS0
    path.write_bytes(path.read_bytes()[:100])
    with pytest.raises(DatasetError) as ei:
        Dataset.open(root)
    _assert_names(ei, path)


def test_autoop_schema_version_2_refused(written):
    root, _ = written
    path = root / "meta" / "autoop.json"
    original = path.read_text()
    meta = json.loads(original)
    assert meta["schema_version"] == SCHEMA_VERSION
    meta["schema_version"] = 2
    path.write_text(json.dumps(meta))
    with pytest.raises(DatasetError, match="schema version") as ei:
        Dataset.open(root)
    _assert_names(ei, path)
    with pytest.raises(DatasetError) as ei:
        DatasetWriter(root)
    _assert_names(ei, path)
    # a refused writer must not keep the dataset locked
    path.write_text(original)
    with DatasetWriter(root) as w:
        assert w.num_episodes == 3


def test_undeclared_extra_column_refused(written):
    root, _ = written
    path = root / DATA0
    table = pq.read_table(path)
    table = table.append_column("observation.secret", pa.array(np.zeros(table.num_rows, dtype=np.float32)))
    pq.write_table(table, path)
    ds = Dataset.open(root)
    with pytest.raises(DatasetError, match=r"observation.secret") as ei:
        ds.episode(0)
    _assert_names(ei, path)


def test_missing_column_refused(written):
    root, _ = written
    path = root / DATA0
    table = pq.read_table(path)
    pq.write_table(table.drop_columns(["action.mode"]), path)
    with pytest.raises(DatasetError, match=r"action.mode") as ei:
        Dataset.open(root).episode(2)
    _assert_names(ei, path)


def test_tampered_values_refused_naming_the_file(written):
    root, _ = written
    path = root / DATA0
    table = pq.read_table(path)
    axes = _np_col(table, "action.axes").copy()
    axes[5, 0] = 3.0  # out of range
    col = pa.FixedSizeListArray.from_arrays(pa.array(axes.reshape(-1)), axes.shape[1])
    table = table.set_column(table.schema.get_field_index("action.axes"), "action.axes", col)
    pq.write_table(table, path)
    with pytest.raises(DatasetError, match="episode 0") as ei:
        Dataset.open(root).episode(0)
    _assert_names(ei, path)


def test_non_empty_non_dataset_dir_refused(tmp_path):
    (tmp_path / "notes.txt").write_text("keep me")
    with pytest.raises(DatasetError, match="not empty") as ei:
        DatasetWriter(tmp_path)
    _assert_names(ei, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]
    assert (tmp_path / "notes.txt").read_text() == "keep me"


def test_root_that_is_a_file_refused(tmp_path):
    path = tmp_path / "file"
    path.write_text("x")
    with pytest.raises(DatasetError) as ei:
        DatasetWriter(path)
    _assert_names(ei, path)


def test_second_concurrent_writer_refused(tmp_path):
    root = tmp_path / "ds"
    eps = some_episodes(90, 2)
    first = DatasetWriter(root)
    first.add(eps[0])
    with pytest.raises(DatasetError, match="another writer") as ei:
        DatasetWriter(root)
    _assert_names(ei, root)
    with pytest.raises(DatasetError, match="another writer"):
        append_episodes(root, eps[1:])
    first.close()
    append_episodes(root, eps[1:])
    assert list(Dataset.open(root)) == eps
