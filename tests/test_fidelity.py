"""The fidelity benchmark (autoop fidelity) on a tiny held-out set: paired rollouts, the stand-still
reference, the statistics, the operator cache, the command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.eval.evaluate import SCRIPTED
from autoop.eval.fidelity import STAND_STILL, run_fidelity
from autoop.eval.fidelity_report import markdown
from autoop.eval.fidelity_set import FIDELITY_V1, SetPart, SetSpec, build_set, open_set, reserved_seed
from autoop.eval.fidelity_stats import group_stats, mean_abs_gap_over_moods, summarize
from autoop.eval.metrics import facing_angles
from autoop.eval.rollout import start_pose
from autoop.model import default_checkpoint

TINY = SetSpec("tiny-test", (SetPart("training", 0.2, 11), SetPart("ignores-robot", 0.1, 12)), episode_seconds=6.0,
               moods=("default", "sad"))
CK = str(default_checkpoint())


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    root = tmp_path_factory.mktemp("fidelity") / "set"
    fset = build_set(root, TINY, workers=1)
    run = run_fidelity(fset, [CK], ["bdx"], seeds=2, workers=1)
    return fset, run


def test_the_set_is_what_its_spec_says_and_refuses_another(tiny):
    fset, _ = tiny
    assert {k: len(v) for k, v in fset.parts.items()} == {"training": 4, "ignores-robot": 2}
    assert {fset.parts["training"].episode(i).meta.mood for i in range(4)} == {"default", "sad"}
    assert fset.parts["ignores-robot"].episode(0).meta.extra["scenario"] == "ignores-robot"
    assert open_set(fset.root).set_hash == fset.set_hash
    with pytest.raises(Exception, match="another definition"):
        build_set(fset.root, FIDELITY_V1)
    assert reserved_seed(FIDELITY_V1.parts[0].seed) == "fidelity-v1/training" and reserved_seed(0) is None
    first = fset.first_of_each_mood("training", 1)
    assert list(first) == ["default", "sad"] and all(len(v) == 1 for v in first.values())
    assert all(fset.parts["training"].episodes[v[0]].meta.mood == m for m, v in first.items())
    assert fset.first_of_each_mood("training", 5, ["sad"]) == {"sad": [i for i in range(4) if
                                                                 fset.parts["training"].episodes[i].meta.mood == "sad"]}


def test_model_and_operator_run_on_the_same_motion_and_seeds_beside_the_stand_still_reference(tiny):
    fset, run = tiny
    keys = {pol: {(r["part"], r["episode"], r["seed"]) for r in run.rows if r["policy"] == pol}
            for pol in (CK, SCRIPTED)}
    want = {(p, i, s) for p, ds in fset.parts.items() for i in range(len(ds)) for s in range(2)}
    assert keys[CK] == keys[SCRIPTED] == want
    for (_pol, _emb, part, i, _s), r in run.rollouts.items():
        human = fset.parts[part].episode(i).human_pose
        assert np.allclose(r.human_poses, human[:len(r.human_poses)])  # the recorded motion, replayed
    stand = [r for r in run.rows if r["policy"] == STAND_STILL]
    assert len(stand) == 6 and all(r["msd"] == 0 and r["walk_fraction"] == 0 for r in stand)
    e = fset.parts["training"].episode(1)
    fixed = np.repeat(start_pose(e)[None], len(e), axis=0)
    row = next(r for r in stand if r["part"] == "training" and r["episode"] == 1)
    assert row["fae_deg"] == pytest.approx(facing_angles(fixed, e.human_pose).mean())


def test_paired_differences_intervals_and_worst_seed(tiny):
    _, run = tiny
    rows = [r for r in run.rows if r["part"] == "training" and r["mood"] == "default"]
    g = group_stats(rows, [CK])
    def per(pol: str, m: str) -> dict:
        return {i: np.mean([r[m] for r in rows if r["policy"] == pol and r["episode"] == i])
                for i in {r["episode"] for r in rows}}

    for m in ("fae_deg", "walk_fraction"):
        e = g["metrics"][m]
        model, op = per(CK, m), per(SCRIPTED, m)
        assert e["diff"] == pytest.approx(np.mean([model[i] - op[i] for i in model]))
        assert e["model"] - e["operator"] == pytest.approx(e["diff"])
        lo, hi = e["diff_ci"]
        assert lo <= e["diff"] <= hi
    worst, op = g["worst_seed"]["model"]["fae_deg"], g["metrics"]["fae_deg"]["operator"]
    assert abs(worst - op) >= abs(g["metrics"]["fae_deg"]["model"] - op) - 1e-9  # the seed farthest off
    ws = g["worse_than_stand_still"]["model"]
    assert ws["of"] == 4 and 0 <= ws["rollouts"] <= 4


def test_the_gap_over_moods_is_the_mean_of_each_moods_absolute_difference(tiny):
    _, run = tiny
    rows = [r for r in run.rows if r["part"] == "training"]
    moods = sorted({r["mood"] for r in rows})
    assert len(moods) >= 2
    per_mood = []
    for mood in moods:
        g = group_stats([r for r in rows if r["mood"] == mood], [CK])["metrics"]["fae_deg"]
        per_mood.append(abs(g["model"] - g["operator"]))
    assert mean_abs_gap_over_moods(rows, CK) == pytest.approx(np.mean(per_mood))
    assert mean_abs_gap_over_moods(rows, SCRIPTED) == 0.0
    # it is a mean of magnitudes: at least the magnitude of the pooled signed difference
    pooled = group_stats(rows, [CK])["metrics"]["fae_deg"]["diff"]
    assert mean_abs_gap_over_moods(rows, CK) >= abs(pooled) - 1e-9


def test_summary_has_every_mood_scenario_observer_and_target(tiny):
    _, run = tiny
    doc = summarize(run, mood_window_s=3.0, discriminator_window_s=2.0)
    e = doc["embodiment"]["bdx"]
    assert set(e["moods"]) == {"default", "sad"} and set(e["scenarios"]) == {"ignores-robot"}
    mr, dc = e["observers"]["mood_recognition"], e["observers"]["discriminator"]
    assert 0 <= mr["operator"] <= 1 and 0 <= mr["model"] <= 1 and 0 <= dc["accuracy"] <= 1
    assert 0 <= dc["motion_accuracy"] <= 1
    pose = ("head.", "torso.", "gait.")  # the motion-only test reads none of the commanded channels
    for p in dc["per_checkpoint"]:
        assert p["top_cues"] and p["motion_top_cues"]
        lo, hi = p["motion_ci_by_episode"]
        assert 0 <= lo <= p["motion_accuracy"] <= hi <= 1 and "equivalent" in p["motion_equivalent_to_chance"]
        assert not any(name.startswith(pose) for name, _ in p["motion_top_cues"])
    assert "on the motion alone" in markdown(doc) and "Strongest cues of" in markdown(doc)
    # the executed posture in place of the commanded channels: every rollout kept its head poses
    assert all(r.head_poses is not None and r.head_poses.shape == r.robot_poses.shape for r in run.rollouts.values())
    assert 0 <= dc["body_accuracy"] <= 1 and "and the executed posture" in markdown(doc)
    for p in dc["per_checkpoint"]:
        lo, hi = p["body_ci_by_episode"]
        assert 0 <= lo <= p["body_accuracy"] <= hi <= 1 and p["body_top_cues"]
        assert not any(name.startswith(pose) for name, _ in p["body_top_cues"])
    assert set(e["targets"]["default"]) == {"fae_deg", "te_m", "walk_fraction", "mode_switches_per_min",
                                            "behaviors_per_min", "falls"}
    assert doc["set"]["set_hash"] == run.set_hash
    json.dumps(doc)


def test_operator_rollouts_come_back_from_the_cache_and_a_broken_file_is_run_again(tiny):
    fset, run = tiny
    files = sorted((fset.root / "operator-rollouts").rglob("*.npz"))
    assert len(files) == 12
    files[0].write_bytes(b"not an npz")
    again = run_fidelity(fset, [], ["bdx"], seeds=2, workers=1)
    op = lambda rows: sorted((r["part"], r["episode"], r["seed"], r["fae_deg"], r["msd"], r["walk_fraction"])  # noqa: E731
                             for r in rows if r["policy"] == SCRIPTED)
    assert op(again.rows) == op(run.rows)
    for k, r in again.rollouts.items():  # the executed head poses come back from the cache too
        np.testing.assert_array_equal(r.head_poses, run.rollouts[k].head_poses)


def test_two_runs_caching_the_same_rollout_at_once_neither_fail_nor_corrupt_it(tiny, tmp_path):
    from concurrent.futures import ThreadPoolExecutor
    from threading import Barrier

    from autoop.eval.fidelity import _load_rollout, _save_rollout

    _, run = tiny
    r = next(v for k, v in run.rollouts.items() if k[0] == SCRIPTED)
    path, writers = tmp_path / "cache" / "e000_s0.npz", 6
    start = Barrier(writers)

    def write(_):
        start.wait()
        for _ in range(15):
            _save_rollout(path, r)

    with ThreadPoolExecutor(writers) as pool:
        list(pool.map(write, range(writers)))  # re-raises a writer's error
    back = _load_rollout(path)
    assert back is not None
    np.testing.assert_array_equal(back.robot_poses, r.robot_poses)
    assert sorted(p.name for p in path.parent.iterdir()) == ["e000_s0.npz"]  # no temporary left behind


def test_the_command_writes_its_table_figure_and_json_and_refuses_a_used_folder(tiny, tmp_path, capsys):
    fset, _ = tiny
    out = tmp_path / "res"
    assert main(["fidelity", "--set", str(fset.root), "--out", str(out), "--embodiment", "bdx", "--seeds", "1",
                 "--workers", "1"]) == 0
    assert {p.name for p in out.iterdir()} == {"fidelity.json", "fidelity.md", "fidelity.png", "rollouts.jsonl"}
    doc = json.loads((out / "fidelity.json").read_text())
    assert doc["set"]["version"] == "tiny-test" and doc["checkpoints"] == [CK]
    assert "| default |" in (out / "fidelity.md").read_text()
    capsys.readouterr()
    assert main(["fidelity", "--set", str(fset.root), "--out", str(out)]) == 2
    assert "already holds files" in capsys.readouterr().err
    assert main(["data", "collect", "--out", str(tmp_path / "d"), "--seed", str(FIDELITY_V1.parts[1].seed),
                 "--minutes", "default=0.1"]) == 2
    assert "fidelity benchmark's held-out set fidelity-v1/outside-ranges" in capsys.readouterr().err


def test_a_population_can_be_the_reference_and_is_cached_apart(tiny):
    from autoop.errors import AutoOpError
    from autoop.eval.rollout import ScriptedPolicy
    from autoop.hri.population import PopulationOperator

    fset, run = tiny
    pop = run_fidelity(fset, [CK], ["bdx"], seeds=1, workers=1, operators="multimodal")
    assert pop.operators == "multimodal"
    folders = {p.name for p in (fset.root / "operator-rollouts").iterdir()}
    assert any(f.endswith("-multimodal") for f in folders) and any(not f.endswith("-multimodal") for f in folders)
    key = lambda r: (r["part"], r["episode"], r["seed"])  # noqa: E731
    scripted = {key(r): r for r in run.rows if r["policy"] == SCRIPTED and r["seed"] == 0}
    ours = {key(r): r for r in pop.rows if r["policy"] == SCRIPTED}
    assert ours.keys() == scripted.keys()  # the same motion and seeds, other operators
    assert any(ours[k]["fae_deg"] != scripted[k]["fae_deg"] for k in ours)
    again = run_fidelity(fset, [], ["bdx"], seeds=1, workers=1, operators="multimodal")  # from its own cache
    assert sorted((key(r), r["fae_deg"]) for r in again.rows if r["policy"] == SCRIPTED) == sorted(
        (k, r["fae_deg"]) for k, r in ours.items())
    assert "`multimodal` population" in markdown(summarize(pop, with_observers=False))
    policy = ScriptedPolicy("multimodal")
    import embodiments

    robot = embodiments.make("bdx")
    try:
        policy.reset("sad", robot, 3)
    finally:
        robot.close()
    assert isinstance(policy.operator, PopulationOperator)
    with pytest.raises(AutoOpError, match="unknown operators 'crowd'; known: scripted"):
        run_fidelity(fset, [], ["bdx"], seeds=1, operators="crowd")
