"""Issue 21, item 3: a poisoned episode is refused before it is written, the writer never commits
non-finite statistics, and one episode can be set aside (quarantine) without touching the rest: the
dataset stays append-only, and training, evaluation, `data info`, `data plot` and the stats honour it.

Every dataset here is written by the real writer; a "poisoned" dataset is one whose files were damaged on
disk the way a pre-issue-21 import of `human_x=1e39` left them (float32 inf in the frames, inf/NaN stats).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from autoop.cli.main import main
from autoop.data.store import Dataset, DatasetWriter, set_quarantine
from autoop.errors import DatasetError
from autoop.eval.evaluate import select_episodes
from autoop.model.config import ModelConfig
from autoop.train.config import TrainConfig
from autoop.train.trainer import prepare_data
from autoop.train.windows import data_fingerprint, split_episodes
from factories import make_episode

DATA0 = "data/chunk-000/file-000.parquet"
EPS0 = "meta/episodes/chunk-000/file-000.parquet"


def _write(root: Path, count: int = 4) -> list:
    eps = [make_episode(k, n=80, mood="happy", start=5.0 * k) for k in range(count)]
    with DatasetWriter(root) as w:
        for e in eps:
            w.add(e)
    return eps


def _poison(root: Path, episode: int) -> None:
    """What the import of a `human_x=1e39` row left before the fix: float32 inf in the frames of ``episode``
    and inf/NaN in its per-episode stats (meta/episodes)."""
    path = root / DATA0
    table = pq.read_table(path)
    ep_idx = table.column("episode_index").to_numpy()
    pose = np.array(table.column("observation.human_pose").combine_chunks().flatten().to_numpy()).reshape(-1, 7)
    pose[np.flatnonzero(ep_idx == episode)[3], 0] = np.inf
    col = pa.FixedSizeListArray.from_arrays(pa.array(pose.reshape(-1).astype(np.float32)), 7)
    pq.write_table(table.set_column(table.schema.get_field_index("observation.human_pose"),
                                    "observation.human_pose", col), path)
    eps = pq.read_table(root / EPS0)
    rows = eps.to_pylist()
    for r in rows:
        if r["episode_index"] == episode:
            r["stats/observation.human_pose/max"][0] = float("inf")
            r["stats/observation.human_pose/mean"][0] = float("inf")
            r["stats/observation.human_pose/std"][0] = float("nan")
    pq.write_table(pa.Table.from_pylist(rows, schema=eps.schema), root / EPS0)


def _bytes(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
            and p.name != ".write.lock"}


def test_writer_refuses_an_episode_with_non_finite_statistics_and_writes_nothing(tmp_path):
    root = tmp_path / "ds"
    _write(root, 2)
    before = _bytes(root)
    bad = make_episode(9, n=80)
    pose = np.array(bad.human_pose)
    pose[10, 0] = np.inf  # past Episode's own check (a frozen dataclass, set as a buggy producer would)
    object.__setattr__(bad, "human_pose", pose)
    refused = pytest.raises(DatasetError, match=r"refusing to write episode 3 .*statistics are not finite "
                                                r"\(observation.human_pose max\[0\] = inf\)")
    with refused, DatasetWriter(root) as w:
        w.add(make_episode(8, n=80))
        w.add(bad)
    assert _bytes(root) == before  # neither episode of the append: nothing written
    assert len(Dataset.open(root)) == 2


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # ds.stats() of the poisoned episode
def test_a_poisoned_dataset_refuses_appends_until_the_episode_is_quarantined(tmp_path):
    root = tmp_path / "ds"
    _write(root)
    _poison(root, 1)
    ds = Dataset.open(root)
    assert not np.isfinite(ds.stats()["observation.human_pose"]["max"][0])
    with pytest.raises(DatasetError, match="episode 1"):  # train and eval fail on the whole dataset
        prepare_data(root, TrainConfig(), ModelConfig(), seed=0)
    before = _bytes(root)
    refused = pytest.raises(DatasetError, match=r"episode\(s\) 1 have non-finite statistics .*autoop data "
                                                r"quarantine --data .* --episode 1")
    with refused, DatasetWriter(root) as w:
        w.add(make_episode(7, n=80))
    assert _bytes(root) == before

    set_quarantine(root, 1, True, "human_x = 1e39 in the source log")
    after = _bytes(root)
    changed = {k for k in after if before.get(k) != after[k]}
    assert changed == {"meta/quarantine.json", "meta/stats.json"}  # no frame or episode file touched
    ds = Dataset.open(root)
    assert ds.usable == [0, 2, 3] and list(ds.quarantine) == [1] and len(ds) == 4
    stats = json.loads((root / "meta" / "stats.json").read_text())
    assert stats["observation.human_pose"]["count"] == [240]
    assert np.isfinite(ds.stats()["observation.human_pose"]["max"]).all()
    data = prepare_data(root, TrainConfig(), ModelConfig(), seed=0)  # trains on the rest
    assert 1 not in data.split.train + data.split.val + data.split.test
    with DatasetWriter(root) as w:  # and takes appends again
        w.add(make_episode(7, n=80))
    assert Dataset.open(root).usable == [0, 2, 3, 4]


def test_readers_honour_the_quarantine_and_release_undoes_it(tmp_path, capsys):
    root = tmp_path / "ds"
    _write(root)
    fp = data_fingerprint(Dataset.open(root))
    set_quarantine(root, 2, True, "operator distracted")
    ds = Dataset.open(root)
    split = split_episodes(ds, 0, 0.25)
    assert 2 not in split.train + split.val + split.test
    assert select_episodes(ds, "all", ["happy"]) == [0, 1, 3]
    assert data_fingerprint(ds) != fp  # a checkpoint trained before knows it saw other data
    assert main(["data", "info", str(root), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["episodes"] == 3 and info["frames"] == 240
    assert [q["episode"] for q in info["quarantined"]] == [2] and info["quarantined"][0]["why"] == "operator distracted"
    assert main(["data", "info", str(root)]) == 0
    assert "in quarantine (left out of everything above" in capsys.readouterr().out

    assert main(["data", "quarantine", "--data", str(root), "--episode", "2", "--release", "--why", "fine"]) == 0
    assert "episode 2 released from quarantine (fine)" in capsys.readouterr().out
    ds = Dataset.open(root)
    assert ds.usable == [0, 1, 2, 3] and data_fingerprint(ds) == fp  # the same data as before again
    assert [e["action"] for e in ds.quarantine_log] == ["quarantine", "release"]
    assert main(["data", "quarantine", "--data", str(root), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert listed["quarantined"] == [] and len(listed["events"]) == 2


@pytest.mark.parametrize(("argv", "message"), [
    (["--episode", "4", "--why", "x"], "episode 4 out of range (dataset has 4 episodes, 0..3)"),
    (["--episode", "1"], "--why: say why episode 1 is set aside"),
    (["--episode", "1", "--why", " "], "say why (--why TEXT)"),
    (["--episode", "0", "--release", "--why", "x"], "episode 0 is not in quarantine"),
    (["--release"], "--why and --release need --episode N"),
])
def test_quarantine_cli_refusals_change_nothing(tmp_path, capsys, argv, message):
    root = tmp_path / "ds"
    _write(root)
    before = _bytes(root)
    assert main(["data", "quarantine", "--data", str(root), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert _bytes(root) == before


def test_quarantining_twice_is_refused_naming_the_first_reason(tmp_path, capsys):
    root = tmp_path / "ds"
    _write(root)
    assert main(["data", "quarantine", "--data", str(root), "--episode", "1", "--why", "bad mocap"]) == 0
    assert main(["data", "quarantine", "--data", str(root), "--episode", "1", "--why", "again"]) == 2
    assert "episode 1 is already in quarantine (since " in capsys.readouterr().err


@pytest.mark.parametrize("text", ["{", '{"events": 3}', '{"events": [{"episode": 9, "action": "quarantine", "why": ""}]}',
                                  '{"events": [{"episode": 0, "action": "delete", "why": ""}]}',
                                  '{"events": [{"episode": 0, "action": "release", "why": ""}]}'])
def test_a_damaged_quarantine_log_is_refused_naming_it(tmp_path, text):
    """A source of truth: ignoring it would silently put the episodes it holds back into training."""
    root = tmp_path / "ds"
    _write(root)
    (root / "meta" / "quarantine.json").write_text(text)
    with pytest.raises(DatasetError, match=r"quarantine\.json"):
        Dataset.open(root)


def test_a_quarantine_waits_for_the_writer_lock(tmp_path):
    root = tmp_path / "ds"
    _write(root)
    with DatasetWriter(root), pytest.raises(DatasetError, match="another writer"):
        set_quarantine(root, 0, True, "x")
    assert not (root / "meta" / "quarantine.json").exists()
