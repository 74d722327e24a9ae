"""Issue 21, item 4: the frame data is covered by checksums written with it, so a byte changed on disk in
``action.axes`` (or any frame column) is found when the episode is read, by ``autoop data info --check``
and by training, naming the file, the episode and the column; the rest of the dataset stays usable.

Every dataset is written by the real writer and damaged on disk afterwards, byte by byte.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from autoop.cli.main import main
from autoop.data.checksums import CHECKSUM_PREFIX, episode_checksums
from autoop.data.features import FEATURES
from autoop.data.store import Dataset, DatasetWriter, set_quarantine
from autoop.errors import DatasetError
from autoop.train.windows import data_fingerprint
from factories import make_episode

DATA0 = "data/chunk-000/file-000.parquet"
EPS0 = "meta/episodes/chunk-000/file-000.parquet"


def _episodes(count: int = 3) -> list:
    return [make_episode(k, n=60, mood="happy", start=5.0 * k) for k in range(count)]


def _write(root: Path, eps: list, flush_each: bool = False) -> None:
    with DatasetWriter(root) as w:
        for e in eps:
            w.add(e)
            if flush_each:
                w.flush()


def _flip_a_decodable_byte(path: Path, column: str) -> None:
    """Flip one byte inside ``column``'s column chunk so that the file still reads, with other values."""
    before = pq.read_table(path).column(column).combine_chunks()
    meta = pq.ParquetFile(path).metadata.row_group(0)
    names = [meta.column(i).path_in_schema for i in range(meta.num_columns)]
    chunk = meta.column(next(i for i, n in enumerate(names) if n.startswith(column + ".") or n == column))
    start = chunk.dictionary_page_offset or chunk.data_page_offset
    data = path.read_bytes()
    for pos in range(start + chunk.total_compressed_size - 1, start + 16, -1):  # values lie after the headers
        damaged = bytearray(data)
        damaged[pos] ^= 0x10
        path.write_bytes(bytes(damaged))
        try:
            after = pq.read_table(path).column(column).combine_chunks()
        except (pa.ArrowException, OSError):
            continue
        if not after.equals(before):
            return
    raise AssertionError(f"no decodable byte flip found in {column}")


def test_each_episode_row_holds_the_checksums_of_its_frames(tmp_path):
    eps = _episodes()
    _write(tmp_path / "ds", eps)
    rows = pq.read_table(tmp_path / "ds" / EPS0).to_pylist()
    ds = Dataset.open(tmp_path / "ds")
    for i, r in enumerate(rows):
        cols = ds.columns([f.name for f in FEATURES], episode=i)
        assert {k[len(CHECKSUM_PREFIX):]: v for k, v in r.items() if k.startswith(CHECKSUM_PREFIX)} \
            == episode_checksums(cols) == ds.episodes[i].checksums
        assert len(ds.episodes[i].checksums) == len(FEATURES)
    # a checksum is of the values, not of the file: episodes flushed one file each get the same ones
    _write(tmp_path / "each", eps, flush_each=True)
    each = Dataset.open(tmp_path / "each")
    assert len({e.data_path for e in each.episodes}) == 3
    assert [e.checksums for e in each.episodes] == [e.checksums for e in ds.episodes]


@pytest.mark.parametrize("column", ["action.axes", "observation.human_pose", "capture_time"])
def test_a_flipped_byte_in_the_frame_data_is_found_naming_file_episode_and_column(tmp_path, column):
    root = tmp_path / "ds"
    _write(root, _episodes())
    _flip_a_decodable_byte(root / DATA0, column)
    ds = Dataset.open(root)  # the metadata is intact: opening stays cheap
    bad = []
    for i in range(len(ds)):
        try:
            ds.episode(i)
        except DatasetError as e:
            bad.append(i)
            msg = str(e)
            assert str(root / DATA0) in msg and f"episode {i}" in msg and column in msg, msg
            assert "autoop data quarantine" in msg
    assert len(bad) == 1  # one byte, one episode; the others read back as written
    # training reads columns, not episodes: it is stopped too, whatever columns it asks for
    with pytest.raises(DatasetError, match=re.escape(column)):
        Dataset.open(root).columns(["action.mode"], episodes=range(3))


def test_the_damaged_episode_in_quarantine_leaves_the_rest_usable(tmp_path):
    root = tmp_path / "ds"
    eps = _episodes()
    _write(root, eps)
    _flip_a_decodable_byte(root / DATA0, "action.axes")
    bad = next(i for i in range(3) if _fails(root, i))
    set_quarantine(root, bad, True, "byte flipped on disk")
    ds = Dataset.open(root)
    cols = ds.columns(["action.axes"], episodes=ds.usable)
    assert cols["action.axes"].shape[0] == sum(len(eps[i]) for i in ds.usable)
    assert ds.verified == set(ds.usable)


def _fails(root: Path, i: int) -> bool:
    try:
        Dataset.open(root).episode(i)
    except DatasetError:
        return True
    return False


def test_an_edit_that_keeps_every_statistic_changes_the_fingerprint_and_is_found(tmp_path):
    """Two frames' commands swapped keep min, max, mean, std and quantiles: only the checksums see it."""
    root = tmp_path / "ds"
    _write(root, _episodes())
    fp = data_fingerprint(Dataset.open(root))
    path = root / DATA0
    table = pq.read_table(path)
    axes = table.column("action.axes").combine_chunks().flatten().to_numpy().reshape(-1, 10).copy()
    axes[[3, 4]] = axes[[4, 3]]
    assert not np.array_equal(axes[3], axes[4])
    col = pa.FixedSizeListArray.from_arrays(pa.array(axes.reshape(-1)), 10)
    pq.write_table(table.set_column(table.schema.get_field_index("action.axes"), "action.axes", col), path)
    with pytest.raises(DatasetError, match=r"episode 0: the frame data of action\.axes"):
        Dataset.open(root).episode(0)
    # the fingerprint covers the checksums: two datasets that differ only by frame order differ
    other = tmp_path / "other"
    eps = _episodes()
    ax = eps[0].commands.axes.copy()
    ax[[3, 4]] = ax[[4, 3]]
    from autoop.data.episode import Episode
    from interface import CommandBatch
    c = eps[0].commands
    eps[0] = Episode(eps[0].meta, eps[0].human_pose, eps[0].robot_pose, eps[0].human_tracked,
                     CommandBatch(c.t, ax, c.mode, c.behavior), fps=eps[0].fps)
    _write(other, eps)
    changed = Dataset.open(other)
    assert changed.episodes[0].stats == Dataset.open(root).episodes[0].stats
    assert data_fingerprint(changed) != fp


def test_a_dataset_written_before_checksums_reads_unchecked(tmp_path, capsys):
    root = tmp_path / "ds"
    _write(root, _episodes())
    fp_with = data_fingerprint(Dataset.open(root))
    path = root / EPS0
    table = pq.read_table(path)
    pq.write_table(table.drop_columns([c for c in table.column_names if c.startswith(CHECKSUM_PREFIX)]), path)
    ds = Dataset.open(root)
    assert all(e.checksums is None for e in ds.episodes)
    assert len(ds.episode(2)) == 60 and not ds.verified
    assert data_fingerprint(ds) != fp_with  # and equal to what the code before checksums computed
    assert main(["data", "info", str(root), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frame_checksums"] == {"verified": 0, "unchecked": 3}


def test_data_info_check_lists_each_damaged_episode_and_fails(tmp_path, capsys):
    root = tmp_path / "ds"
    _write(root, _episodes())
    assert main(["data", "info", str(root), "--check"]) == 0
    out = capsys.readouterr().out
    assert "frame data: 3 episode(s) match their checksums (every usable episode read in full: --check)" in out
    _flip_a_decodable_byte(root / DATA0, "action.axes")
    assert main(["data", "info", str(root), "--check"]) == 2
    out, err = capsys.readouterr()
    assert "the frame data of action.axes does not match" in out
    assert "1 of 3 usable episode(s) failed the check" in err and "the others are intact" in err
    bad = next(i for i in range(3) if _fails(root, i))
    assert main(["data", "quarantine", "--data", str(root), "--episode", str(bad), "--why", "flipped byte"]) == 0
    capsys.readouterr()
    assert main(["data", "info", str(root), "--check", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["frame_checksums"] == {"verified": 2, "unchecked": 0} and doc["episodes"] == 2
