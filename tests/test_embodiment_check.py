"""``autoop embodiment check``: the probe's JSON shape and that it measures (short probes only)."""

from __future__ import annotations

import json

import pytest

from autoop.cli.main import main


def test_check_json_shape_and_measurement(capsys):
    code = main(["embodiment", "check", "bdx", "--json", "--probe", "stand", "--probe", "forward_50",
                 "--probe", "head_yaw_sweep"])
    out = capsys.readouterr().out
    assert code == 0
    report = json.loads(out)
    assert report["embodiment"] == "bdx" and report["realtime_factor"] > 0
    probes = {p["name"]: p for p in report["probes"]}
    assert set(probes) == {"stand", "forward_50", "head_yaw_sweep"}
    fwd = probes["forward_50"]
    assert set(fwd) >= {"commanded", "measured", "fell", "assist_mean", "assist_peak", "realtime_factor"}
    assert fwd["commanded"]["vx"] == pytest.approx(0.25)  # 50% of bdx's 0.5 m/s
    assert abs(fwd["measured"]["vx"] - 0.25) < 0.05 and not fwd["fell"]
    assert fwd["assist_peak"] == 0.0
    assert abs(probes["stand"]["measured"]["vx"]) < 0.02
    assert probes["head_yaw_sweep"]["error"]["head_yaw"] < 0.1


def test_check_unknown_probe_and_robot(capsys):
    assert main(["embodiment", "check", "bdx", "--probe", "moonwalk"]) == 2
    assert "unknown probe 'moonwalk'" in capsys.readouterr().err
    assert main(["embodiment", "check", "robotx"]) == 2
    assert "unknown embodiment 'robotx'" in capsys.readouterr().err


def test_list(capsys):
    assert main(["embodiment", "list", "--json"]) == 0
    names = [e["name"] for e in json.loads(capsys.readouterr().out)["embodiments"]]
    assert "bdx" in names
