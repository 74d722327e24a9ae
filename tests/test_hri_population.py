"""Operator populations (autoop.hri.population, issue 18): named operators whose discrete reactions differ
for the same situation, drawn per episode and per decision from the seed; the default (scripted) collection
is unchanged."""

from __future__ import annotations

import hashlib
import json
from dataclasses import replace

import numpy as np
import pytest

import embodiments
from autoop.cli.main import main
from autoop.data.store import Dataset
from autoop.errors import AutoOpError
from autoop.hri.collect import CollectConfig, plan_jobs, run_job
from autoop.hri.operator import POLICIES, ScriptedOperator
from autoop.hri.population import (
    POPULATIONS,
    PROFILES,
    SCRIPTED,
    PopulationOperator,
    decision_rng,
    make_operator,
    operator_kinds,
    population,
)
from interface import MOODS, behavior, channel_index
from interface.timing import DT

YAW, VY = channel_index("walk.yaw_rate"), channel_index("walk.vy")


@pytest.fixture(scope="module")
def caps():
    r = embodiments.make("bdx")
    yield r.capabilities()
    r.close()


def drive(op, people, mode: str = "walk"):
    """Feed ``op`` the person at each ``(seconds, (x, y))`` of ``people`` in the robot-heading frame (a robot
    standing still); the (T, 10) axes it sent."""
    out, t = [], 0.0
    for seconds, xy in people:
        for _ in range(round(seconds / DT)):
            out.append(op.act(t, np.array([xy[0], xy[1], 1.7, 1.0, 0.0, 0.0, 0.0]), np.zeros(3), mode).axes)
            t += DT
    return np.array(out)


def test_the_default_collection_keeps_its_fingerprint_and_data():
    # computed with the code before operator populations existed (commit 2a223d0)
    cfg = CollectConfig({"default": 0.1, "happy": 0.1}, seed=11, episode_seconds=6.0)
    assert cfg.operators == SCRIPTED and cfg.fingerprint() == "99ff61eba76d3ebf"
    assert CollectConfig({"default": 8.0, "sad": 2.5}, seed=3).fingerprint() == "b533dd1794ec3109"
    assert replace(cfg, operators="multimodal").fingerprint() != cfg.fingerprint()
    job = plan_jobs(cfg)[0]
    ep = run_job(job, cfg).episode
    h = hashlib.sha256()
    for a in (ep.human_pose, ep.robot_pose, ep.human_tracked, ep.commands.axes, ep.commands.mode, ep.commands.behavior):
        h.update(np.ascontiguousarray(a).tobytes())
    assert (job.mood, job.seed, h.hexdigest()[:16]) == ("default", 1543073156, "f8e2061176af3cba")
    assert ep.meta.operator == "scripted-default"
    assert not {"operators", "decisions", "operator_style"} & set(ep.meta.extra)


def test_two_approach_sides_give_opposite_yaw_and_sidestep_for_the_same_person(caps):
    # the person 3 m straight ahead: the scripted operator heads straight at them; a population operator
    # swings out left or right, by its decision
    means = {}
    for p_left in (1.0, 0.0):
        prof = replace(PROFILES[2], p_left=p_left, p_follow=1.0)
        op = PopulationOperator("default", caps, np.random.default_rng(0), prof, np.random.default_rng(0))
        axes = drive(op, [(2.5, (3.0, 0.0))])[-50:]
        means[p_left] = (axes[:, YAW].mean(), axes[:, VY].mean())
        assert [d.kind for d in op.decisions] == ["follow", "approach_side"]
        assert op.decisions[1].choice == ("left" if p_left else "right")
        assert op.decisions[0].distance == pytest.approx(3.0) and op.decisions[0].bearing == pytest.approx(0.0)
    assert means[1.0][0] > 0.3 and means[0.0][0] < -0.3
    assert means[1.0][1] > 0.3 and means[0.0][1] < -0.3
    scripted = drive(ScriptedOperator("default", caps, np.random.default_rng(0)), [(2.5, (3.0, 0.0))])[-50:]
    assert abs(scripted[:, YAW].mean()) < 0.15 and abs(scripted[:, VY].mean()) < 0.1


def test_wait_or_follow_and_turn_away_direction_are_decisions(caps):
    waits = PopulationOperator("default", caps, np.random.default_rng(1), replace(PROFILES[0], p_follow=0.0),
                               np.random.default_rng(1))
    axes = drive(waits, [(1.2, (3.0, 0.0))])
    assert waits.decisions[0].choice == "wait" and waits.mode == "stand" and np.abs(axes[:, YAW]).max() < 0.2
    # sad, the person 0.9 m ahead, a little to the left: the scripted operator turns the short way (right);
    # this operator turns the way its decision says
    for p_left, sign in ((1.0, 1.0), (0.0, -1.0)):
        op = PopulationOperator("sad", caps, np.random.default_rng(2), replace(PROFILES[2], p_left=p_left),
                                np.random.default_rng(2))
        axes = drive(op, [(3.0, (0.9, 0.1))])
        assert op.decisions[0].kind == "turn_away"
        assert sign * axes[-25:, YAW].mean() > 0.3
    scripted = drive(ScriptedOperator("sad", caps, np.random.default_rng(2)), [(3.0, (0.9, 0.1))])
    assert scripted[-25:, YAW].mean() < -0.3


def test_decisions_are_drawn_per_episode_and_per_decision_from_the_seed(caps):
    # the person moves off and comes back again and again: one follow decision (and a side) each time
    people = [(4.0, (3.0, 0.0)), (3.0, (1.2, 0.0))] * 8

    def episode(seed):
        op = make_operator("multimodal", "default", caps, np.random.default_rng(seed), seed)
        drive(op, people)
        return op.profile.name, [(d.kind, d.choice) for d in op.decisions]

    assert episode(3) == episode(3)  # deterministic for a seed
    runs = [episode(s) for s in range(8)]
    assert len({name for name, _ in runs}) >= 2  # the operator is drawn per episode
    assert len({tuple(d) for _, d in runs}) == len(runs)
    sides = [c for _, d in runs for k, c in d if k == "approach_side"]
    assert {"left", "right"} <= set(sides)
    # within one episode of the undecided operator, both sides and both follow choices come up
    op = PopulationOperator("default", caps, np.random.default_rng(0), PROFILES[2], decision_rng(0))
    drive(op, people)
    chosen = {(d.kind, d.choice) for d in op.decisions}
    assert {("approach_side", "left"), ("approach_side", "right"), ("follow", "follow"), ("follow", "wait")} <= chosen


def test_profiles_keep_each_moods_behaviors_and_differ_in_habits():
    for prof in PROFILES:
        for mood in MOODS:
            pol = prof.policy(mood)
            assert set(pol.behaviors) == set(POLICIES[mood].behaviors)  # favourites only rescale the mood's own
            assert 0.0 <= pol.energy <= 1.0
            g = prof.greeting(mood)
            assert g is None or mood in behavior(g).moods
        style = prof.style(np.random.default_rng(0))
        assert 0.85 * prof.reaction_delay <= style.reaction_delay <= 1.15 * prof.reaction_delay
    a, b = PROFILES[0], PROFILES[1]
    assert a.policy("default").energy < b.policy("default").energy and a.p_left > 0.5 > b.p_left
    assert a.policy("default").behaviors["nod"] > b.policy("default").behaviors["nod"]


def test_collect_with_the_switch_records_operators_and_decisions(tmp_path, capsys):
    out = tmp_path / "ds"
    assert main(["data", "collect", "--out", str(out), "--minutes", "default=0.1,sad=0.1", "--episode-seconds", "6",
                 "--seed", "2", "--workers", "1", "--operators", "multimodal", "--top-up-rounds", "0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["collected"] == 2
    ds = Dataset.open(out)
    names = {p.name for p in POPULATIONS["multimodal"].profiles}
    fingerprint = CollectConfig({"default": 0.1, "sad": 0.1}, seed=2, episode_seconds=6.0, top_up_rounds=0,
                                operators="multimodal").fingerprint()
    for i in range(len(ds)):
        ep = ds.episode(i)
        assert ep.meta.operator in names and ep.meta.extra["operators"] == "multimodal"
        assert ep.meta.extra["collection"] == fingerprint
        assert set(ep.meta.extra["operator_style"]) >= {"reaction_delay", "smoothing", "noise"}
        for d in ep.meta.extra["decisions"]:
            assert set(d) == {"t", "kind", "choice", "distance", "bearing"} and d["t"] < ep.duration
    # the same command without the switch is another collection: refused in the same directory
    assert main(["data", "collect", "--out", str(out), "--minutes", "default=0.1,sad=0.1", "--episode-seconds", "6",
                 "--seed", "2", "--workers", "1", "--top-up-rounds", "0"]) != 0
    assert "another collection" in capsys.readouterr().err


def test_unknown_population_and_operator_names_list_the_known_ones(capsys):
    assert operator_kinds() == ("scripted", "multimodal")
    with pytest.raises(AutoOpError, match=r"unknown operators 'crowd'; known: scripted, multimodal"):
        CollectConfig({"default": 1.0}, operators="crowd")
    with pytest.raises(AutoOpError, match=r"unknown operator population 'scripted'; known: multimodal"):
        population("scripted")
    with pytest.raises(AutoOpError, match=r"unknown operator 'op_z' in population multimodal; known: op_a, op_b, op_c"):
        population("multimodal").profile("op_z")
    assert main(["data", "collect", "--out", "/tmp/never-made-pop", "--operators", "crowd"]) == 2
    err = capsys.readouterr().err
    assert "--operators: unknown operator kind 'crowd'" in err and "scripted, multimodal" in err
    with pytest.raises(ValueError, match="p_left"):
        replace(PROFILES[0], p_left=1.5)
