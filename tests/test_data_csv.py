"""CSV import: resampling onto the 50 Hz grid and the refusal of bad rows."""

from __future__ import annotations

import csv
import hashlib
from pathlib import Path

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.data.csv_log import CsvImportOptions, read_csv_log
from autoop.data.store import Dataset
from autoop.errors import CsvImportError
from factories import make_log
from interface import yaw_of

EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "session.csv"


def rewrite_cell(path: Path, line: int, column: str, value: str) -> None:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    rows[line - 1][rows[0].index(column)] = value
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)


def test_resamples_onto_exact_grid(tmp_path):
    path = tmp_path / "log.csv"
    src = make_log(path)
    ep, report = read_csv_log(path)
    t = ep.capture_time
    assert t[0] == 0.0 and ep.meta.extra["time_origin"] == src["t"][0]
    np.testing.assert_allclose(np.diff(t), 0.02, atol=1e-9)
    t_end = src["t"][-1] - src["t"][0]
    assert t[-1] <= t_end + 1e-9 and t[-1] + 0.02 > t_end
    s = t
    # linear signals come back exactly (up to float32 storage)
    np.testing.assert_allclose(ep.human_pose[:, 0], 2.0 + 0.3 * s, atol=1e-5)
    np.testing.assert_allclose(ep.commands.axes[:, 0], 0.2 + 0.1 * s, atol=1e-6)
    # slerp between yaw-only quaternions is exactly the interpolated yaw
    np.testing.assert_allclose(yaw_of(ep.human_pose[:, 3:]), 0.5 * s, atol=1e-5)
    np.testing.assert_allclose(yaw_of(ep.robot_pose[:, 3:]), -0.2 * s, atol=1e-5)
    assert (ep.human_pose[:, 3] >= 0).all()  # sign-canonical
    assert ep.meta.mood == "happy" and ep.meta.source == "csv:log.csv"
    assert report.rows == 400 and report.frames == len(ep)
    assert 90 < report.source_rate_hz < 130


def test_modes_held_and_events_on_nearest_frame(tmp_path):
    path = tmp_path / "log.csv"
    src = make_log(path)
    ep, report = read_csv_log(path)
    t0 = src["t"][0]
    switch = src["t"][200] - t0  # first stand row, on the episode clock
    grid = ep.capture_time
    expected_mode = np.where(grid + 1e-9 >= switch, 1, 0)
    np.testing.assert_array_equal(ep.commands.mode, expected_mode)
    events = np.flatnonzero(ep.commands.behavior)
    assert list(ep.commands.behavior[events]) == [4, 1]
    for k, row in zip(events, (100, 300)):
        assert k == round((src["t"][row] - t0) * 50)
    assert report.behavior_events == 2 and report.behavior_events_shifted == 0


def test_two_events_on_one_frame_shift_to_next(tmp_path):
    path = tmp_path / "log.csv"
    n = 400
    beh = np.zeros(n, dtype=int)
    beh[10], beh[11] = 4, 4  # ~9 ms apart: same 20 ms frame
    make_log(path, behaviors=beh)
    ep, report = read_csv_log(path)
    events = np.flatnonzero(ep.commands.behavior)
    assert len(events) == 2 and events[1] == events[0] + 1
    assert report.behavior_events_shifted == 1


def test_untracked_rows_may_be_blank_and_flag_frames(tmp_path):
    path = tmp_path / "log.csv"
    n = 400
    tracked = np.ones(n, dtype=bool)
    tracked[100:150] = False
    make_log(path, human_tracked=tracked)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    blank = [rows[0].index(c) for c in ("human_x", "human_y", "human_z", "human_qw", "human_qx", "human_qy", "human_qz")]
    for r in range(101, 151):  # data row r - 1 is list row r
        for c in blank:
            rows[r][c] = ""
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)
    ep, report = read_csv_log(path)
    assert report.untracked_frames > 0
    assert not ep.human_tracked.all() and ep.human_tracked[0] and ep.human_tracked[-1]
    assert np.isfinite(ep.human_pose).all()


@pytest.mark.parametrize(
    "line,column,value,message",
    [
        (12, "human_qw", "nan", "not a finite number"),
        (30, "walk.vx", "inf", "not a finite number"),
        (40, "robot_x", "abc", "not a number"),
        (50, "walk.vy", "1.5", "outside the stick range"),
        (60, "gait.energy", "-0.2", "outside the trigger range"),
        (70, "mode", "run", "unknown mode"),
        (80, "behavior", "moonwalk", "unknown behavior"),
        (90, "time", "0.0", "not after the previous row"),
        (95, "human_qw", "0.5", "has norm"),
        (99, "human_tracked", "yes", "not 0 or 1"),
        (110, "mood", "sad", "changes within the file"),
    ],
)
def test_bad_cell_names_file_line_and_column(tmp_path, line, column, value, message):
    path = tmp_path / "bad.csv"
    make_log(path)
    rewrite_cell(path, line, column, value)
    with pytest.raises(CsvImportError) as err:
        read_csv_log(path)
    text = str(err.value)
    assert message in text
    assert str(path) in text
    assert column in text
    if column != "mood":
        assert f"line {line}" in text and err.value.line == line


def test_behavior_in_wrong_mode_is_refused(tmp_path):
    path = tmp_path / "log.csv"
    make_log(path)
    rewrite_cell(path, 20, "behavior", "dance")  # a walk row; dance is stand-only
    with pytest.raises(CsvImportError, match=r"line 20.*'behavior'.*may only start in mode"):
        read_csv_log(path)


def test_missing_and_unknown_columns(tmp_path):
    path = tmp_path / "log.csv"
    make_log(path)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    drop = rows[0].index("head.yaw")
    with open(tmp_path / "missing.csv", "w", newline="") as f:
        csv.writer(f).writerows([r[:drop] + r[drop + 1:] for r in rows])
    with pytest.raises(CsvImportError, match=r"missing required column.*head.yaw"):
        read_csv_log(tmp_path / "missing.csv")
    rows[0][drop] = "head.yaww"
    with open(tmp_path / "unknown.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    with pytest.raises(CsvImportError, match=r"missing required column.*head.yaw; unknown column.*head.yaww"):
        read_csv_log(tmp_path / "unknown.csv")


def test_short_rows_empty_file_and_gaps(tmp_path):
    path = tmp_path / "log.csv"
    make_log(path)
    lines = path.read_text().splitlines()
    lines[5] = ",".join(lines[5].split(",")[:-3])
    (tmp_path / "short.csv").write_text("\n".join(lines) + "\n")
    with pytest.raises(CsvImportError, match=r"line 6.*fields"):
        read_csv_log(tmp_path / "short.csv")
    (tmp_path / "empty.csv").write_text("")
    with pytest.raises(CsvImportError, match="empty file"):
        read_csv_log(tmp_path / "empty.csv")
    n = 400
    src = make_log(path)
    t = src["t"].copy()
    t[200:] += 2.0
    make_log(path, t=t)
    with pytest.raises(CsvImportError, match=r"line 202.*gap of 2"):
        read_csv_log(path)
    ep, _ = read_csv_log(path, CsvImportOptions(max_gap=3.0))
    assert len(ep) > n // 2


def test_clamping_counts_values(tmp_path):
    path = tmp_path / "log.csv"
    make_log(path)
    rewrite_cell(path, 10, "walk.vx", "1.2")
    rewrite_cell(path, 11, "walk.vx", "1.3")
    rewrite_cell(path, 12, "gait.energy", "1.01")
    ep, report = read_csv_log(path, CsvImportOptions(clamp=True))
    assert report.clamped == {"walk.vx": 2, "gait.energy": 1}
    assert ep.commands.axes.max() <= 1.0
    assert ep.meta.extra["clamped"] == {"walk.vx": 2, "gait.energy": 1}


def test_mood_option_conflicts_with_column(tmp_path):
    path = tmp_path / "log.csv"
    make_log(path)
    with pytest.raises(CsvImportError, match="says mood 'happy' but 'sad'"):
        read_csv_log(path, CsvImportOptions(mood="sad"))


@pytest.mark.parametrize(("column", "value"), [("human_x", "1e39"), ("human_y", "1e30"), ("robot_z", "-51"),
                                             ("robot_x", "1.2e4")])
def test_implausible_position_names_file_line_column_and_value(tmp_path, column, value):
    """Issue 21: `human_x=1e39` imported with exit 0 and poisoned the dataset's stats (float32 inf)."""
    path = tmp_path / "far.csv"
    make_log(path)
    rewrite_cell(path, 57, column, value)
    with pytest.raises(CsvImportError, match=rf"line 57, column '{column}': value {value} m is outside the "
                                             r"plausible range \[-50, 50\] m") as err:
        read_csv_log(path)
    assert str(path) in str(err.value) and err.value.line == 57 and err.value.column == column


def test_cli_import_of_an_implausible_row_writes_nothing(tmp_path, capsys):
    path = tmp_path / "session.csv"
    path.write_text(EXAMPLE.read_text())
    rewrite_cell(path, 40, "human_x", "1e39")
    out = tmp_path / "ds"
    assert main(["data", "import", str(path), str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{path}: line 40, column 'human_x': value 1e39 m is outside the plausible range" in err
    assert not out.exists()


def test_the_same_file_twice_is_refused_unless_allowed(tmp_path, capsys):
    """Issue 21, item 5: the content hash of each imported file is kept with its episode."""
    ds = tmp_path / "ds"
    copy = tmp_path / "renamed.csv"
    copy.write_bytes(EXAMPLE.read_bytes())
    assert main(["data", "import", str(EXAMPLE), str(ds)]) == 0
    capsys.readouterr()
    digest = Dataset.open(ds).episodes[0].meta.extra["source_sha256"]
    assert digest == "sha256:" + hashlib.sha256(EXAMPLE.read_bytes()).hexdigest()
    before = {p: p.read_bytes() for p in ds.rglob("*") if p.is_file() and p.name != ".write.lock"}
    for argv in ([str(EXAMPLE)], [str(copy)]):  # the same bytes under another name too
        assert main(["data", "import", *argv, str(ds)]) == 2
        err = capsys.readouterr().err
        assert f"{argv[0]}: already imported into {ds} as episode 0 (csv:session.csv, the same content: sha256:" in err
        assert "--allow-duplicate" in err
    other = tmp_path / "other.csv"
    make_log(other)
    assert main(["data", "import", str(other), str(copy), str(ds)]) == 2  # one duplicate: nothing of the rest
    capsys.readouterr()
    assert {p: p.read_bytes() for p in ds.rglob("*") if p.is_file() and p.name != ".write.lock"} == before
    assert main(["data", "import", str(other), str(other), str(ds)]) == 2
    assert f"{other}: the same content as {other}" in capsys.readouterr().err
    assert main(["data", "import", str(copy), str(ds), "--allow-duplicate"]) == 0
    assert len(Dataset.open(ds)) == 2


def test_shipped_example_imports():
    ep, report = read_csv_log(EXAMPLE)
    assert report.rows == 400 and len(ep) == report.frames
    assert set(np.unique(ep.commands.mode)) == {0, 1}
