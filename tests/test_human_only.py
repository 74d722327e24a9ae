"""Human-only tracks: import (--human-only, --split), the robot's start-pose rule, evaluation on them, the
error when a split is empty, and training leaving them out."""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.data.csv_log import CsvImportOptions, read_csv_log
from autoop.data.human_only import (
    CAPTURE_CENTER_M,
    CAPTURE_SIZE_M,
    START_DISTANCE_M,
    human_only_episodes,
    robot_start_pose,
)
from autoop.data.store import Dataset, DatasetWriter
from autoop.errors import AutoOpError, CsvImportError, DatasetError
from autoop.eval.evaluate import select_episodes
from autoop.eval.metrics import closest_approach
from autoop.train.windows import split_episodes
from factories import make_episode
from interface import MODES, NEUTRAL, quat_from_yaw, yaw_of

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "human_only.csv"
SESSION = ROOT / "docs" / "examples" / "session.csv"
HEADER = ["time", "human_x", "human_y", "human_z", "human_qw", "human_qx", "human_qy", "human_qz", "human_tracked"]


def _write_track(path: Path, xy0=(0.0, 0.0), heading=0.0, seconds=2.0, tracked_from=0, header=HEADER) -> Path:
    """A person walking straight along ``heading`` from ``xy0`` at 0.5 m/s, 50 Hz rows."""
    with open(path, "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(header)
        for k in range(int(seconds * 50) + 1):
            t = k / 50
            x, y = xy0[0] + 0.5 * t * math.cos(heading), xy0[1] + 0.5 * t * math.sin(heading)
            q = quat_from_yaw(heading)
            row = [f"{t:.2f}", f"{x:.4f}", f"{y:.4f}", "1.7", *(f"{v:.6f}" for v in q), "1" if k >= tracked_from else "0"]
            w.writerow(row[: len(header)])
    return path


def _facing_deg(robot: np.ndarray, head: np.ndarray) -> float:
    d = head[:2] - robot[:2]
    err = math.atan2(d[1], d[0]) - float(yaw_of(robot[3:]))
    return abs(math.degrees(math.atan2(math.sin(err), math.cos(err))))


def test_the_rule_constants_are_the_projects_own():
    from autoop.hri.operator import POLICIES
    from embodiments.scene import CaptureVolume

    assert START_DISTANCE_M == POLICIES["default"].distance
    assert CAPTURE_CENTER_M == CaptureVolume().center and CAPTURE_SIZE_M == CaptureVolume().size


def test_import_writes_the_start_pose_neutral_commands_and_the_marks(tmp_path):
    path = _write_track(tmp_path / "walk.csv", xy0=(-1.0, 0.5), heading=0.3, tracked_from=5)
    ep, report = read_csv_log(path, CsvImportOptions(human_only=True, split="test"))
    first = int(np.argmax(ep.human_tracked))
    head = ep.human_pose[first].astype(np.float64)
    robot = ep.robot_pose.astype(np.float64)
    # the rule: START_DISTANCE_M in front of the person's first tracked pose, facing them, on every frame
    assert np.hypot(*(robot[0, :2] - head[:2])) == pytest.approx(START_DISTANCE_M, abs=1e-5)
    assert _facing_deg(robot[0], head) == pytest.approx(0.0, abs=1e-3)
    ahead = head[:2] + START_DISTANCE_M * np.array([math.cos(0.3), math.sin(0.3)])
    np.testing.assert_allclose(robot[0, :2], ahead, atol=1e-5)
    assert np.all(robot == robot[0]) and robot[0, 2] == 0.0
    np.testing.assert_array_equal(ep.commands.axes, np.tile(NEUTRAL, (len(ep), 1)))
    assert set(ep.commands.mode) == {MODES.index("stand")} and not ep.commands.behavior.any()
    extra = ep.meta.extra
    assert extra["human_only"] is True and extra["split"] == "test" and ep.meta.operator == "none"
    assert extra["start_pose"]["side"] == "front" and extra["start_pose"]["frame"] == first
    assert report.human_only and report.start_pose == extra["start_pose"]


@pytest.mark.parametrize(("xy0", "heading", "side"), [
    ((2.5, 0.0), 0.0, "left"),          # in front is outside the 6 m volume (x 3.7): the person's left
    ((2.5, 2.5), 0.0, "right"),         # front and left are outside: right (y 1.3)
    ((2.5, 2.5), math.pi / 4, "behind"),  # front, left and right outside: behind, towards the centre
])
def test_the_rule_keeps_the_robot_inside_the_capture_volume(xy0, heading, side):
    n = 3
    human = np.tile(np.concatenate([[*xy0, 1.7], quat_from_yaw(heading)]), (n, 1))
    start = robot_start_pose(human, np.ones(n, bool))
    assert start.side == side
    assert np.all(np.abs(start.pose[:2]) <= 3.0)
    assert np.hypot(*(start.pose[:2] - np.asarray(xy0))) == pytest.approx(START_DISTANCE_M)
    assert _facing_deg(start.pose, human[0]) == pytest.approx(0.0, abs=1e-6)


def test_human_only_refusals_name_file_line_and_column(tmp_path):
    opts = CsvImportOptions(human_only=True)
    missing = _write_track(tmp_path / "missing.csv", header=[h for h in HEADER if h != "human_qz"])
    with pytest.raises(CsvImportError, match=r"missing\.csv.*line 1, column 'human_qz'.*human-only"):
        read_csv_log(missing, opts)
    # an operator log given --human-only is refused, not silently stripped of its operator
    with pytest.raises(CsvImportError, match=r"session\.csv.*line 1, column 'robot_x'.*without --human-only"):
        read_csv_log(SESSION, opts)
    bad = _write_track(tmp_path / "far.csv")
    with open(bad, newline="") as f:
        rows = list(csv.reader(f))
    rows[4][1] = "120.0"  # line 5: a position beyond POSITION_LIMIT_M
    with open(bad, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    with pytest.raises(CsvImportError, match=r"far\.csv.*line 5, column 'human_x'.*plausible range"):
        read_csv_log(bad, opts)
    # and a human-only track without the flag misses the operator columns
    with pytest.raises(CsvImportError, match="missing required column"):
        read_csv_log(EXAMPLE)


def test_cli_import_refuses_operator_flags_and_duplicates(tmp_path, capsys):
    ds = tmp_path / "ds"
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only", "--operator", "op1"]) == 2
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only", "--clamp"]) == 2
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only", "--split", "dev"]) == 2
    assert "--operator" in capsys.readouterr().err
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"][0]["human_only"] is True
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only"]) == 2
    assert "already imported" in capsys.readouterr().err


def test_import_split_is_stored_as_collection_stores_it(tmp_path, capsys):
    ds = tmp_path / "ds"
    assert main(["data", "import", str(SESSION), str(ds), "--split", "test"]) == 0
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only"]) == 0
    eps = Dataset.open(ds).episodes
    assert eps[0].meta.extra["split"] == "test" and "split" not in eps[1].meta.extra  # default: none, i.e. train
    assert select_episodes(Dataset.open(ds), "test", ["default"]) == [0]
    capsys.readouterr()
    assert main(["data", "info", str(ds)]) == 0
    out = capsys.readouterr().out
    assert "human-only: 1 of 2 episodes" in out and "split: 0 train / 1 test" in out
    assert main(["data", "info", str(ds), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["human_only"] == 1
    # the channel statistics are the operator log's alone, not diluted by the human-only neutral commands
    alone = tmp_path / "alone"
    assert main(["data", "import", str(SESSION), str(alone), "--json"]) == 0
    capsys.readouterr()
    assert main(["data", "info", str(alone), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["channels"] == info["channels"]


def test_no_episodes_error_names_the_splits_there_are(tmp_path, capsys):
    ds = tmp_path / "ds"
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only"]) == 0
    capsys.readouterr()
    with pytest.raises(AutoOpError) as e:
        select_episodes(Dataset.open(ds), "test", ["default"])
    msg = str(e.value)
    assert "no test episodes of mood default" in msg and "1 train episode(s) (default 1)" in msg
    assert "imported episodes count as train unless imported with --split test" in msg
    assert "--split train" in msg
    assert main(["eval", "--data", str(ds), "--embodiment", "bdx", "--seeds", "1"]) == 2
    err = capsys.readouterr().err
    assert "imported with --split test" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(AutoOpError, match="--mood default"):
        select_episodes(Dataset.open(ds), "train", ["happy"])


def test_eval_replays_a_human_only_test_track_with_walk_fraction_and_closest_approach(tmp_path, capsys):
    ds = tmp_path / "ds"
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only", "--split", "test"]) == 0
    capsys.readouterr()
    argv = ["eval", "--checkpoint", str(ROOT / "autoop" / "checkpoints" / "default"), "--data", str(ds),
            "--split", "test", "--embodiment", "bdx", "--seeds", "1", "--seconds", "2", "--workers", "1"]
    assert main([*argv, "--out", str(tmp_path / "out")]) == 0
    out = capsys.readouterr().out
    header = out.splitlines()[0].split()
    assert "walk" in header and "closest" in header
    rows = [line.split() for line in out.splitlines()[2:4]]
    assert {r[0] for r in rows} == {"default", "scripted"}
    doc = json.loads((tmp_path / "out" / "eval.json").read_text())
    md = (tmp_path / "out" / "eval.md").read_text()
    assert "walk fraction" in md and "closest [m]" in md
    for policy, per in doc["summary"].items():
        s = per["bdx"]["default"]
        walk = s["walk_fraction"][0]
        assert 0.0 <= walk <= 1.0
        row = next(r for r in rows if policy.endswith(r[0]))
        assert header[-4:] == ["walk", "closest", "m", "RTF"]  # the last columns: walk, closest m, RTF
        assert float(row[-3]) == pytest.approx(walk, abs=0.005)
        assert float(row[-2]) == pytest.approx(s["closest_m"][0], abs=0.005)
    for r in doc["rollouts"]:
        assert r["seconds"] == pytest.approx(2.0) and 0.0 <= r["closest_m"] < START_DISTANCE_M + 2.0


def test_the_rollout_starts_where_the_rule_put_the_robot(tmp_path):
    import embodiments
    from autoop.eval.rollout import ScriptedPolicy, rollout

    ep, _ = read_csv_log(EXAMPLE, CsvImportOptions(human_only=True, split="test"))
    robot = embodiments.make("bdx")
    try:
        r = rollout(robot, ep, ScriptedPolicy(), seed=0, seconds=0.2)
    finally:
        robot.close()
    first = r.robot_poses[0]
    head = ep.human_pose[0].astype(np.float64)
    assert np.hypot(*(first[:2] - head[:2])) == pytest.approx(START_DISTANCE_M, abs=0.02)
    assert _facing_deg(first, head) < 2.0
    assert r.metrics()["closest_m"] == pytest.approx(closest_approach(r.robot_poses, r.human_poses))


def test_closest_approach_by_hand():
    robot = np.tile(np.concatenate([[0.0, 0.0, 0.3], quat_from_yaw(0.0)]), (3, 1))
    human = robot.copy()
    human[:, :3] = [[3.0, 4.0, 1.7], [0.6, 0.8, 1.7], [0.0, -2.0, 1.7]]
    assert closest_approach(robot, human) == pytest.approx(1.0)  # the ground plane only


def _mixed_dataset(root: Path, tmp: Path) -> Path:
    with DatasetWriter(root) as writer:
        for i in range(3):
            writer.add(make_episode(i, n=70, mood="happy", extra={"split": "train"}))
    assert main(["data", "import", str(EXAMPLE), str(root), "--human-only", "--mood", "happy"]) == 0
    assert main(["data", "import", str(EXAMPLE), str(root), "--human-only", "--split", "test",
                 "--allow-duplicate"]) == 0
    return root


def test_training_leaves_human_only_episodes_out(tmp_path, capsys):
    ds = _mixed_dataset(tmp_path / "ds", tmp_path)
    assert human_only_episodes(Dataset.open(ds)) == [3, 4]
    split = split_episodes(Dataset.open(ds), seed=0, val_fraction=0.3)
    assert not {3, 4} & set(split.train + split.val + split.test)
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"preset": "tiny", "batch_size": 8, "eval_every": 2, "checkpoint_every": 2,
                               "log_every": 1, "val_max_windows": 8}))
    capsys.readouterr()
    run = tmp_path / "run"
    assert main(["train", "--data", str(ds), "--out", str(run), "--config", str(cfg), "--steps", "2",
                 "--quiet", "--threads", "1"]) == 0
    err = capsys.readouterr().err
    assert "left out 2 human-only episode(s)" in err and "episodes 3, 4" in err
    from autoop.model import load_checkpoint

    recorded = load_checkpoint(run)[1]["extra"]["split"]
    assert recorded["train"] and not {3, 4} & set(recorded["train"] + recorded["val"] + recorded["test"])


def test_training_refuses_a_dataset_of_human_only_tracks(tmp_path, capsys):
    ds = tmp_path / "ds"
    assert main(["data", "import", str(EXAMPLE), str(ds), "--human-only"]) == 0
    cfg = tmp_path / "cfg.json"
    cfg.write_text(json.dumps({"preset": "tiny", "steps": 2}))
    with pytest.raises(DatasetError, match="human-only tracks"):
        from autoop.model.config import ModelConfig
        from autoop.train.config import load_train_config
        from autoop.train.trainer import prepare_data

        prepare_data(ds, load_train_config(str(cfg)), ModelConfig(), seed=0)
    capsys.readouterr()
    assert main(["train", "--data", str(ds), "--out", str(tmp_path / "run"), "--config", str(cfg), "--quiet"]) == 2
    assert "no operator commands to imitate" in capsys.readouterr().err
    assert not (tmp_path / "run" / "model.safetensors").exists()
    shutil.rmtree(ds)
