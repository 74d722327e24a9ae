"""Simulated studies end to end (slow: rollouts in MuJoCo with a freshly trained tiny checkpoint)."""

from __future__ import annotations

from pathlib import Path

import pytest

from autoop.cli.main import main
from autoop.eval.simulated_study import SimulationConfig, simulate, with_trial_seconds
from studies.analyze import analyze_dir
from studies.errors import StudyError
from studies.protocol import load_protocol
from studies.sheets import load_study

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


def _dataset(root: Path, per_mood: dict[str, list[str]]) -> Path:
    """Synthetic episodes (tests/factories.py): for each mood, one episode per split named."""
    from autoop.data.store import append_episodes
    from factories import make_episode

    eps, seed = [], 0
    for mood, splits in per_mood.items():
        for split in splits:
            eps.append(make_episode(seed, n=60, mood=mood, embodiment="bdx", extra={"split": split}))
            seed += 1
    append_episodes(root, eps)
    return root


MOODS5 = ("default", "happy", "sad", "angry", "shy")


def test_one_replayed_motion_is_refused_before_any_rollout(tmp_path, capsys):
    """The discriminator holds each replayed human motion out as a whole: with one there is no held-out fold
    (it used to fail after every rollout with a raw scikit-learn traceback)."""
    data = _dataset(tmp_path / "ds", {m: ["test", "train", "train"] for m in MOODS5})
    cfg = SimulationConfig("unused-checkpoint", str(data), ("bdx",), participants=2, seconds=2.0, episodes=1)
    with pytest.raises(StudyError, match=r"at least 2 episodes of mood 'default'.*--episodes 1 caps it"):
        simulate(cfg, tmp_path / "sim")
    assert not (tmp_path / "sim").exists()
    assert main(["study", "simulate", "--data", str(data), "--episodes", "1", "--out", str(tmp_path / "sim")]) == 2
    err = capsys.readouterr().err  # refused by the argument layer (autoop/cli/args.py)
    assert "--episodes: expected an integer in [2, " in err and not (tmp_path / "sim").exists()


def test_grouped_folds_need_two_groups():
    from studies.observers import ObserverConfig, _folds

    with pytest.raises(ValueError, match="at least 2 groups; got 1"):
        _folds(["a", "a", "b", "b"], [7, 7, 7, 7], ObserverConfig())
    assert _folds(["a", "a", "b", "b"], [0, 1, 2, 3], ObserverConfig()).n_splits == 2
    assert _folds(["a", "a", "b", "b"], [0, 1, 2, 2], ObserverConfig()).n_splits == 2  # b in one group: fine
    # one window per label (short episodes): sklearn's raw "n_splits=2 cannot be greater than the number of
    # members in each class" before
    with pytest.raises(ValueError, match=r"needs a label with at least 2 windows; every label has fewer \(a: 1, b: 1"):
        _folds(["a", "b"], [0, 1], ObserverConfig())
