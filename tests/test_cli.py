"""The autoop command line: schema, data import, data info, help and errors."""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from autoop.cli.main import build_parser, main
from factories import make_log
from test_data_csv import rewrite_cell

ROOT = Path(__file__).resolve().parents[1]


def run_cli(capsys, *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_schema_json_lists_channels_modes_moods_catalog(capsys):
    code, out, _ = run_cli(capsys, "schema", "--json")
    assert code == 0
    s = json.loads(out)
    assert [c["name"] for c in s["channels"]] == [
        "walk.vx", "walk.vy", "walk.yaw_rate", "head.pitch", "head.yaw", "head.roll", "head.height",
        "torso.pitch", "torso.roll", "gait.energy",
    ]
    assert s["modes"] == ["walk", "stand"]
    assert [m["name"] for m in s["moods"]] == ["default", "happy", "sad", "angry", "shy"]
    assert len(s["behaviors"]) >= 8
    for b in s["behaviors"]:
        assert {"id", "name", "button", "duration", "modes", "moods"} <= set(b)
    assert all(len(v) <= 8 for v in s["behaviors_per_mood"].values())


def test_schema_text(capsys):
    code, out, _ = run_cli(capsys, "schema")
    assert code == 0 and "walk.vx" in out and "dance" in out and "shy" in out


def test_import_nan_row_fails_naming_line_and_column(capsys, tmp_path):
    log = tmp_path / "log.csv"
    make_log(log)
    rewrite_cell(log, 17, "robot_qz", "NaN")
    out_dir = tmp_path / "ds"
    code, _, err = run_cli(capsys, "data", "import", str(log), str(out_dir))
    assert code == 2
    assert re.search(r"log\.csv: line 17, column 'robot_qz': value 'NaN' is not a finite number", err)
    assert not (out_dir / "meta" / "info.json").exists()


def test_import_jittered_csv_then_info_reports_50_fps(capsys, tmp_path):
    log = tmp_path / "log.csv"
    src = make_log(log)
    out_dir = tmp_path / "ds"
    code, out, _ = run_cli(capsys, "data", "import", str(log), str(out_dir), "--embodiment", "bdx",
                           "--operator", "op1", "--participant", "p07", "--json")
    assert code == 0
    report = json.loads(out)
    assert report["episodes"][0]["rows"] == len(src["t"])
    code, out, _ = run_cli(capsys, "data", "info", str(out_dir), "--json")
    assert code == 0
    info = json.loads(out)
    assert info["fps"] == 50
    assert info["episodes"] == 1
    frames = report["episodes"][0]["frames"]
    assert info["frames"] == frames
    assert info["minutes_per_mood"]["happy"] == pytest.approx(frames / 50 / 60)
    assert info["behavior_counts"]["nod"] == 1 and info["behavior_counts"]["dance"] == 1
    assert info["embodiments"] == ["bdx"] and info["participants"] == ["p07"]
    assert set(info["channels"]) >= {"walk.vx", "gait.energy"}
    assert info["channels"]["gait.energy"]["mean"] == pytest.approx(0.5, abs=1e-6)
    meta = json.loads((out_dir / "meta" / "info.json").read_text())
    assert meta["fps"] == 50 and meta["total_frames"] == frames


def test_import_appends_and_one_bad_file_writes_nothing(capsys, tmp_path):
    good, bad = tmp_path / "good.csv", tmp_path / "bad.csv"
    make_log(good)
    make_log(bad, seed=1)
    out_dir = tmp_path / "ds"
    assert run_cli(capsys, "data", "import", str(good), str(out_dir))[0] == 0
    before = sorted(p.relative_to(out_dir) for p in out_dir.rglob("*.parquet"))
    rewrite_cell(bad, 40, "walk.vx", "7")
    code, _, err = run_cli(capsys, "data", "import", str(good), str(bad), str(out_dir))
    assert code == 2 and "line 40" in err and "'walk.vx'" in err
    assert sorted(p.relative_to(out_dir) for p in out_dir.rglob("*.parquet")) == before
    code, out, _ = run_cli(capsys, "data", "info", str(out_dir), "--json")
    assert json.loads(out)["episodes"] == 1
    code, _, err = run_cli(capsys, "data", "import", str(good), str(out_dir), "--mood", "happy")
    assert code == 2 and "already imported" in err  # the same file again (issue 21): asked for below
    assert run_cli(capsys, "data", "import", str(good), str(out_dir), "--mood", "happy", "--allow-duplicate")[0] == 0
    code, out, _ = run_cli(capsys, "data", "info", str(out_dir))
    assert code == 0 and "2 episodes" in out


def test_info_on_missing_or_corrupt_dataset(capsys, tmp_path):
    code, _, err = run_cli(capsys, "data", "info", str(tmp_path / "nope"))
    assert code == 2 and "no such dataset directory" in err
    (tmp_path / "ds" / "meta").mkdir(parents=True)
    (tmp_path / "ds" / "meta" / "info.json").write_text("{\"codebase_version\": ")
    code, _, err = run_cli(capsys, "data", "info", str(tmp_path / "ds"))
    assert code == 2 and "info.json" in err and "corrupt JSON" in err


def _all_subparsers(parser, prefix=()):
    yield prefix
    for action in parser._actions:
        if action.__class__.__name__ == "_SubParsersAction":
            for name, sub in action.choices.items():
                yield from _all_subparsers(sub, prefix + (name,))


def test_help_everywhere(capsys):
    for path in _all_subparsers(build_parser()):
        with pytest.raises(SystemExit) as e:
            main([*path, "--help"])
        assert e.value.code == 0
        assert "usage: autoop" in capsys.readouterr().out


def test_installed_entry_point_version():
    out = subprocess.run(["autoop", "--version"], capture_output=True, text=True, check=True).stdout
    assert out.startswith("autoop ")


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    commands = re.findall(r"```bash\n(.*?)\n```", readme, re.DOTALL)
    test_cmd = next(c for c in commands if "pytest" in c)
    assert test_cmd.strip() in ci
