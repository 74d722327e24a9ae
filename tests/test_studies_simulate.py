"""Simulated studies end to end (slow: rollouts in MuJoCo with a freshly trained tiny checkpoint)."""

from __future__ import annotations

from pathlib import Path

import pytest

from autoop.cli.main import main
from studies.analyze import analyze_dir
from studies.errors import StudyError
from studies.protocol import load_protocol
from studies.sheets import load_study
from studies.simulate import SimulationConfig, simulate, with_trial_seconds

DATA = Path("/work/runs/ds37")


def test_trial_seconds_are_rewritten_in_the_copied_protocol():
    p = with_trial_seconds(load_protocol("paper"), 7.5)
    assert [b.trial_seconds for b in p.blocks] == [7.5, 7.5] and "trial_seconds = 7.5" in p.text


@pytest.mark.slow
@pytest.mark.skipif(not DATA.exists(), reason="needs the 37-minute simulated dataset")
def test_simulated_study_writes_ordinary_sheets(tmp_path):
    run = tmp_path / "tiny"
    assert main(["train", "--data", str(DATA), "--out", str(run), "--config", "tiny"]) == 0
    cfg = SimulationConfig(str(run), str(DATA), ("bdx",), participants=2, seconds=6.0, episodes=2,
                           window_seconds=3.0, workers=2)
    dirs = simulate(cfg, tmp_path / "sim")
    study = load_study(dirs["bdx"])
    assert len(study.responses) == len(study.schedule.trials) == 16
    assert {r.source for r in study.responses} == {"sim:mood-observer", "sim:discriminator"}
    r = analyze_dir(dirs["bdx"])
    assert r["complete"] and r["simulation"]["rollouts"] == 16  # every trial is its own rollout
    assert r["simulation"]["operator"]["operator"]["windows"] > 0
    with pytest.raises(StudyError, match="already holds a study"):
        simulate(cfg, tmp_path / "sim")
