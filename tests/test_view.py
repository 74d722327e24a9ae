"""``autoop view`` and ``autoop eval --rrd``: recordings on a Rerun timeline, written headless and read back
with Rerun's own reader (rerun.chunk.RrdReader), no mocks."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun.chunk

from autoop.cli.main import main
from autoop.data.store import Dataset
from autoop.hri.collect import CollectConfig, collect
from interface import BEHAVIOR_NAMES, CHANNEL_NAMES, MODES

SHIPPED = Path(__file__).resolve().parents[1] / "autoop" / "checkpoints" / "default"


def read_back(path: Path) -> dict[str, list[rerun.chunk.Chunk]]:
    """The recording in the .rrd ``path`` as its chunks per entity path, through Rerun's reader."""
    reader = rerun.chunk.RrdReader(path)
    assert len(reader.recordings()) == 1
    out: dict[str, list] = {}
    for chunk in reader.stream().collect().stream().to_chunks():
        out.setdefault(chunk.entity_path, []).append(chunk)
    return out


def column(chunks: list, name: str) -> list:
    """One column of an entity's non-static chunks, in frame order (every chunk carries the ``frame`` index)."""
    rows = []
    for c in chunks:
        if c.is_static:
            continue
        rb = c.to_record_batch()
        if name not in rb.schema.names:
            continue
        rows += list(zip(rb.column("frame").to_pylist(), rb.column(name).to_pylist()))
    return [v for _, v in sorted(rows, key=lambda r: r[0])]


def frames(chunks: list) -> list[int]:
    return sorted(f for c in chunks if not c.is_static for f in c.to_record_batch().column("frame").to_pylist())


def scalar(values: list) -> np.ndarray:
    return np.array([v[0] for v in values], dtype=np.float64)


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("view") / "ds"
    collect(root, CollectConfig({"default": 0.17}, seed=3, episode_seconds=5.0), workers=1)
    return root


def test_an_episode_reads_back_frame_for_frame(dataset, tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    out = tmp_path / "ep0.rrd"
    assert main(["view", str(dataset), "--episode", "0", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert f"rrd: {out}" in captured.out and f"rerun {out}" in captured.err  # no display: how to open it
    ep = Dataset.open(dataset).episode(0)
    n = len(ep)
    got = read_back(out)

    expected = {"/world/capture_volume", "/world/human", "/world/robot", "/world/human_path", "/world/robot_path",
                "/world/human/marker", "/world/robot/marker", "/tracked", "/state/mode", "/state/tracked",
                "/events/mode", "/info", *(f"/channels/{c}" for c in CHANNEL_NAMES)}
    assert expected <= set(got)
    for entity in ("/world/human", "/world/robot", "/tracked", *(f"/channels/{c}" for c in CHANNEL_NAMES)):
        assert frames(got[entity]) == list(range(n)), entity  # one row per frame on the timeline
    for i, c in enumerate(CHANNEL_NAMES):
        np.testing.assert_array_equal(scalar(column(got[f"/channels/{c}"], "Scalars:scalars")),
                                      ep.commands.axes[:, i].astype(np.float64))
    np.testing.assert_array_equal(scalar(column(got["/tracked"], "Scalars:scalars")), ep.human_tracked.astype(float))
    # poses in the world frame, the quaternion reordered to Rerun's x-y-z-w
    trans = np.array([v[0] for v in column(got["/world/robot"], "Transform3D:translation")])
    quat = np.array([v[0] for v in column(got["/world/robot"], "Transform3D:quaternion")])
    np.testing.assert_allclose(trans, ep.robot_pose[:, :3], atol=1e-6)
    np.testing.assert_allclose(quat, ep.robot_pose[:, [4, 5, 6, 3]], atol=1e-6)
    # mode switches as states and events, at the frames they happen
    modes = [MODES[m] for m in ep.commands.mode]
    switches = [k for k in range(n) if k == 0 or modes[k] != modes[k - 1]]
    assert frames(got["/state/mode"]) == switches
    assert [s[0] for s in column(got["/state/mode"], "StateChange:state")] == [modes[k] for k in switches]
    events = [(int(k), BEHAVIOR_NAMES[b]) for k, b in enumerate(ep.commands.behavior) if b > 0]
    if events:
        assert frames(got["/events/behavior"]) == [k for k, _ in events]
        assert [t[0] for t in column(got["/events/behavior"], "TextLog:text")] == [f"behavior {b}" for _, b in events]
    # the capture volume: the scene's 6 m x 6 m rectangle on the ground, closed
    strip = np.array(got["/world/capture_volume"][0].to_record_batch().column("LineStrips3D:strips").to_pylist()[0][0])
    assert strip.shape == (5, 3) and np.ptp(strip[:, 0]) == 6.0 and np.ptp(strip[:, 1]) == 6.0
    assert (strip[:, 2] == 0).all()
    # the file opens as it is
    assert main(["view", str(out)]) == 0


def test_bad_sources_are_one_line_errors(dataset, tmp_path, capsys):
    for argv, message in (
        ([str(dataset), "--episode", "99"], "episode 99 out of range"),
        ([str(tmp_path / "missing")], "no such dataset directory or .rrd file"),
        ([str(tmp_path)], "not an AutoOp dataset"),
        ([str(dataset), "--out", str(tmp_path / "x.txt")], "ending in .rrd"),
        ([str(dataset), "--episode", "-1"], "--episode"),
    ):
        assert main(["view", *argv]) == 2, argv
        assert message in capsys.readouterr().err, argv
    assert main(["view", str(dataset), "--out", str(tmp_path / "ok.rrd"), "--no-viewer"]) == 0
    assert main(["view", str(tmp_path / "ok.rrd"), "--episode", "1"]) == 2
    assert "is an .rrd file already" in capsys.readouterr().err
    bad = tmp_path / "bad.rrd"
    bad.write_bytes(b"not a recording")
    assert main(["view", str(bad)]) == 2
    assert "not a readable Rerun recording" in capsys.readouterr().err


def test_eval_writes_the_rrd_of_each_rollout_with_its_video(dataset, tmp_path, capsys):
    rrd, video = tmp_path / "rrd", tmp_path / "first.mp4"
    assert main(["eval", "--checkpoint", str(SHIPPED), "--data", str(dataset), "--split", "all", "--seeds", "1",
                 "--seconds", "1", "--workers", "1", "--json", "--rrd", str(rrd), "--video", str(video)]) == 0
    capsys.readouterr()
    episodes = sorted(Dataset.open(dataset).usable)
    names = {f"{p}_bdx_episode{i}_seed0.rrd" for p in ("default", "scripted") for i in episodes}
    assert {p.name for p in rrd.iterdir()} == names
    first = read_back(rrd / f"default_bdx_episode{episodes[0]}_seed0.rrd")
    assert frames(first["/world/robot"]) == list(range(50))  # 1 s of 50 Hz ticks
    assert frames(first["/channels/walk.vx"]) == list(range(50))
    assert "/state/mode" in first and "/events/mode" in first
    # the video of the same rollout on the same timeline: 25 frames, frame i after tick 2 (i + 1)
    assert "/video" in first
    assert frames(first["/video"]) == [2 * (i + 1) for i in range(25)]
    other = read_back(rrd / f"scripted_bdx_episode{episodes[0]}_seed0.rrd")
    assert "/video" not in other and frames(other["/tracked"]) == list(range(50))
