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


def test_check_help_prints_single_percent_signs(capsys):
    """Issue 20: the description is printed as written, so "50%%" showed its two signs."""
    with pytest.raises(SystemExit) as e:
        main(["embodiment", "check", "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert "%%" not in out and "50% and 100% of the vx range" in " ".join(out.split())


def test_random_probe_is_named_after_its_length(capsys):
    """Issue 20: `--random-seconds 20` used to run a probe still called random_60s."""
    from embodiments.check import probes, random_probe_name

    assert [random_probe_name(s) for s in (60.0, 20.0, 7.5)] == ["random_60s", "random_20s", "random_7.5s"]
    import embodiments

    robot = embodiments.make("bdx")
    try:
        names = [p.name for p in probes(robot, 0, 20.0)]
        assert "random_20s" in names and "random_60s" not in names
        assert [p.name for p in probes(robot, 0)].count("random_60s") == 1  # the default length keeps its name
        rand = next(p for p in probes(robot, 0, 20.0) if p.name == "random_20s")
        assert sum(seg[0] for seg in rand.segments) == pytest.approx(20.0)  # the name is its real length
    finally:
        robot.close()
    assert main(["embodiment", "check", "bdx", "--json", "--probe", "random", "--random-seconds", "0.5"]) == 0
    assert [p["name"] for p in json.loads(capsys.readouterr().out)["probes"]] == ["random_0.5s"]
    assert main(["embodiment", "check", "bdx", "--probe", "random_60s", "--random-seconds", "20"]) == 2
    assert "unknown probe 'random_60s'" in capsys.readouterr().err
