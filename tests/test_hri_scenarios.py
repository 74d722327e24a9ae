"""Held-out kinds of simulated people (autoop.hri.scenarios): each does what its name says, and the
default people are unchanged."""

from __future__ import annotations

import numpy as np
import pytest

from autoop.errors import AutoOpError
from autoop.hri.collect import CollectConfig, plan_jobs
from autoop.hri.human import PARTICIPANT_RANGES, Habits, SimulatedHuman, sample_participants
from autoop.hri.scenarios import SCENARIOS, TRAINING, scenario
from embodiments.scene import CaptureVolume

VOLUME = CaptureVolume()
ROBOT = np.array([0.0, 0.0, 0.6, 1.0, 0.0, 0.0, 0.0])


def run(name: str, seconds: float, seed: int, person: int = 0):
    """(activities, head poses) of person ``person`` of scenario ``name`` next to a robot at the origin."""
    s = scenario(name)
    p = sample_participants(6, seed, s.ranges)[person]
    human = SimulatedHuman(p, VOLUME, np.random.default_rng(seed), s.habits)
    acts, poses = [], []
    for _ in range(round(seconds / 0.02)):
        poses.append(human.step(0.02, ROBOT))
        acts.append(human.activity)
    return np.array(acts), np.array(poses)


def test_unknown_scenario_and_bad_habits_are_refused():
    with pytest.raises(AutoOpError, match=r"unknown scenario 'nobody'.*training"):
        scenario("nobody")
    with pytest.raises(AutoOpError, match="unknown scenario"):
        CollectConfig({"default": 1.0}, scenario="nobody")
    with pytest.raises(ValueError, match="unknown activity 'dance'"):
        Habits(activity_weights=(("dance", 2.0),))
    with pytest.raises(ValueError, match="stand_seconds"):
        Habits(stand_seconds=(5.0, 1.0))


def test_training_people_keep_their_collections_fingerprint_and_participants():
    # the fingerprint of a collection made before scenarios existed (computed with that code)
    assert CollectConfig({"default": 8.0, "sad": 2.5}, seed=3).fingerprint() == "b533dd1794ec3109"
    assert CollectConfig({"default": 8.0, "sad": 2.5}, seed=3, scenario="stands-long").fingerprint() != "b533dd1794ec3109"
    assert sample_participants(6, 4) == sample_participants(6, 4, PARTICIPANT_RANGES)
    assert scenario(TRAINING).habits == Habits()


def test_outside_ranges_people_are_beyond_every_changed_training_range():
    s = scenario("outside-ranges")
    people = plan_jobs(CollectConfig({"default": 6.0}, seed=5, scenario="outside-ranges"))
    changed = [k for k in PARTICIPANT_RANGES if s.ranges[k] != PARTICIPANT_RANGES[k]]
    assert len(changed) >= 5
    for job in people:
        for k in changed:
            lo, hi = PARTICIPANT_RANGES[k]
            v = getattr(job.participant, k)
            assert not lo <= v <= hi, (k, v)


def test_a_person_who_ignores_the_robot_never_approaches_backs_off_or_glances():
    seen = set()
    for seed in range(3):
        acts, _ = run("ignores-robot", 90.0, seed)
        seen |= set(acts.tolist())
        assert not {"approach", "circle", "back_off"} & set(acts.tolist())
    assert {"wander", "stand"} <= seen
    # the training people, on the same seeds, do approach or circle or back off
    assert any({"approach", "circle", "back_off"} & set(run(TRAINING, 90.0, seed)[0].tolist()) for seed in range(3))


def test_stands_long_people_stand_most_of_the_time_and_pass_close_people_come_close():
    stand = np.mean([np.mean(run("stands-long", 120.0, seed)[0] == "stand") for seed in range(3)])
    base = np.mean([np.mean(run(TRAINING, 120.0, seed)[0] == "stand") for seed in range(2)])
    assert stand > 0.6 > base
    close = min(np.hypot(*run("passes-close", 120.0, seed)[1][:, :2].T).min() for seed in range(2))
    usual = min(np.hypot(*run(TRAINING, 120.0, seed)[1][:, :2].T).min() for seed in range(2))
    assert close < 0.55 < usual


def test_every_scenario_has_a_description_and_full_ranges():
    for s in SCENARIOS.values():
        assert s.description and set(s.ranges) == set(PARTICIPANT_RANGES)
