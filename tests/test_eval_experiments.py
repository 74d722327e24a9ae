"""Closed-loop evaluation of a tiny trained checkpoint: reproducible, the CLI's outputs, the paper's table."""

from __future__ import annotations

import json

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.eval.evaluate import SCRIPTED, evaluate
from autoop.eval.experiments import orderings, paper_table
from autoop.hri.collect import CollectConfig, collect


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = tmp_path_factory.mktemp("eval")
    data = root / "ds"
    collect(data, CollectConfig({"default": 0.3}, seed=2, episode_seconds=6.0), workers=1)
    run = root / "run"
    assert main(["train", "--data", str(data), "--out", str(run), "--config", "tiny", "--quiet", "--threads", "1"]) == 0
    return data, run


def test_evaluation_is_reproducible_and_has_every_metric(trained):
    data, run = trained
    a = evaluate(data, [str(run), SCRIPTED], ["bdx"], seeds=2, seconds=2.0, workers=1)
    b = evaluate(data, [str(run), SCRIPTED], ["bdx"], seeds=2, seconds=2.0, workers=1)
    keys = ("fae_deg", "te_m", "msd", "fell", "behaviors_per_min", "mode_switches_per_min", "untracked_fraction")
    for ra, rb in zip(a.rows, b.rows):
        assert {k: ra[k] for k in keys} == {k: rb[k] for k in keys}
    s = a.summary[str(run)]["bdx"]["default"]
    assert set(keys) <= set(s) and all(len(v) == 2 and np.isfinite(v).all() for v in s.values())
    assert s["rollouts"][0] == 2 * len({r["episode"] for r in a.rows})  # every test episode, both seeds


def test_eval_cli_writes_json_markdown_and_trajectories(trained, tmp_path, capsys):
    data, run = trained
    out = tmp_path / "ev"
    code = main(["eval", "--checkpoint", str(run), "--data", str(data), "--seeds", "1", "--seconds", "2",
                 "--workers", "1", "--json", "--out", str(out)])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    assert set(doc["summary"]) == {str(run), SCRIPTED}
    assert (out / "eval.md").read_text().startswith("| policy |")
    assert (out / "trajectories_run_bdx.png").stat().st_size > 1000
    assert (out / "trajectories_scripted_bdx.png").exists()


def test_eval_cli_renders_a_video_of_the_first_rollout(trained, tmp_path, capsys):
    import imageio.v2 as imageio

    data, run = trained
    video = tmp_path / "first.mp4"
    assert main(["eval", "--checkpoint", str(run), "--data", str(data), "--seeds", "1", "--seconds", "1",
                 "--workers", "1", "--no-scripted", "--json", "--video", str(video)]) == 0
    frames = imageio.mimread(str(video))
    assert len(frames) == 25 and frames[0].ndim == 3  # 1 s at 25 fps
    assert np.std(frames[-1]) > 5  # a rendered scene, not a blank image


def test_eval_can_take_a_population_as_the_reference(trained, capsys):
    data, _ = trained
    docs = {}
    for kind in ("scripted", "multimodal"):
        assert main(["eval", "--data", str(data), "--seeds", "1", "--seconds", "3", "--workers", "1", "--json",
                     "--operators", kind]) == 0
        docs[kind] = json.loads(capsys.readouterr().out)
    assert docs["multimodal"]["operators"] == "multimodal" and docs["scripted"]["operators"] == "scripted"
    rows = {k: [(r["episode"], r["msd"]) for r in d["rollouts"]] for k, d in docs.items()}
    assert [e for e, _ in rows["scripted"]] == [e for e, _ in rows["multimodal"]]
    assert rows["scripted"] != rows["multimodal"]  # other operators drove the same replayed people
    assert main(["eval", "--data", str(data), "--operators", "crowd"]) == 2
    assert "unknown operator kind 'crowd'" in capsys.readouterr().err


def test_eval_cli_refuses_bad_names(trained, capsys):
    data, run = trained
    assert main(["eval", "--checkpoint", str(run), "--data", str(data), "--embodiment", "robodog"]) == 2
    assert "unknown embodiment 'robodog'" in capsys.readouterr().err
    assert main(["eval", "--data", str(data), "--mood", "grumpy", "--workers", "1"]) == 2
    assert "unknown mood 'grumpy'" in capsys.readouterr().err


def test_eval_all_skips_a_robot_that_cannot_be_built_and_refuses_it_by_name(trained, tmp_path, monkeypatch, capsys):
    data, _ = trained
    monkeypatch.setenv("AUTOOP_G1_CONTROLLER", "unitree")  # g1 on Unitree's policy, whose files are not here
    monkeypatch.setenv("AUTOOP_G1_POLICY", str(tmp_path / "no_policy_here"))
    assert main(["eval", "--data", str(data), "--embodiment", "all", "--seeds", "1", "--seconds", "1",
                 "--workers", "1", "--json"]) == 0
    captured = capsys.readouterr()
    assert "skipping embodiment 'g1'" in captured.err and "AUTOOP_G1_POLICY" in captured.err
    assert set(json.loads(captured.out)["summary"][SCRIPTED]) == {"bdx", "talos"}
    assert main(["eval", "--data", str(data), "--embodiment", "g1", "--workers", "1"]) == 2
    assert "embodiment 'g1' cannot be built here" in capsys.readouterr().err


def test_paper_table_and_orderings(trained, tmp_path):
    data, _ = trained
    doc = paper_table(data, tmp_path / "exp", config="tiny", seeds=1, steps=10, seconds=2.0,
                      variants=["transformer", "ours", "wo_human"], workers=1, log=lambda s: None)
    assert set(doc["table"]) == {"transformer", "Ours 25 frames", "w/o human", "scripted operator"}
    md = (tmp_path / "exp" / "table.md").read_text()
    assert "| Ours 25 frames |" in md and "holds on our data" in md
    checks = {c["claim"]: c["holds"] for c in doc["orderings"]}
    assert checks["w/o commands is jerky (higher MSD than ours)"] is None  # not trained here
    # a second call reuses the finished runs
    again = paper_table(data, tmp_path / "exp", config="tiny", seeds=1, steps=10, seconds=2.0,
                        variants=["ours"], workers=1, log=lambda s: None)
    timing = ("policy_ms_per_tick", "real_time_factor")
    same = {k: v for k, v in again["table"]["Ours 25 frames"].items() if k not in timing}
    assert same == {k: v for k, v in doc["table"]["Ours 25 frames"].items() if k not in timing}


def test_paper_table_cli_trains_with_the_given_seed(trained, tmp_path, capsys):
    data, _ = trained
    out = tmp_path / "seeded"
    assert main(["experiments", "table", "--data", str(data), "--out", str(out), "--config", "tiny", "--steps", "5",
                 "--seeds", "1", "--seconds", "1", "--variants", "transformer", "--train-seed", "3",
                 "--workers", "1"]) == 0
    assert "training seed 3" in capsys.readouterr().out
    assert json.loads((out / "table.json").read_text())["train_seed"] == 3
    assert json.loads((out / "runs" / "transformer" / "config.json").read_text())["seed"] == 3


def test_the_diversity_figure_writes_its_numbers_and_takes_the_runtime_options(tmp_path, capsys):
    from autoop.model import default_checkpoint

    ck, out = str(default_checkpoint()), tmp_path / "div"
    assert main(["experiments", "diversity", "--checkpoint", ck, "--out", str(out), "--runs", "2", "--seconds",
                 "1.5", "--discrete", "argmax", "--mode-hold", "0"]) == 0
    assert "runs leave the start" in capsys.readouterr().out
    d = json.loads((out / "diversity_bdx_default.json").read_text())
    assert (out / "diversity_bdx_default.png").exists()
    assert d["runtime"]["discrete"] == "argmax" and d["runtime"]["mode_hold"] == 0 and d["runs"] == 2
    fd = d["final_distance_m"]
    assert fd["min"] <= fd["mean"] <= fd["max"] and 0 <= d["left_start"] <= 2 and 0 <= d["walk_fraction"] <= 1
    assert main(["experiments", "diversity", "--checkpoint", ck, "--out", str(out), "--as-operator", "op_a"]) == 2
    assert "--as-operator" in capsys.readouterr().err
    assert main(["experiments", "diversity", "--operators", "multimodal", "--out", str(out), "--runs", "2",
                 "--seconds", "1"]) == 0
    pop = json.loads((out / "diversity_bdx_default_multimodal.json").read_text())
    assert pop["operators"] == "multimodal" and pop["checkpoint"] is None and pop["runs"] == 2
    assert main(["experiments", "diversity", "--out", str(out)]) == 2
    assert "one of the two" in capsys.readouterr().err
    assert main(["experiments", "diversity", "--operators", "scripted", "--out", str(out), "--mode-hold", "1"]) == 2
    assert "a model's" in capsys.readouterr().err


def test_diversity_numbers_by_hand():
    from types import SimpleNamespace

    from autoop.eval.experiments import diversity_numbers

    def run(end, modes):
        return SimpleNamespace(robot_poses=np.array([[0.0, 0.0, 0.0], [*end, 0.0]]), modes=modes)

    d = diversity_numbers([run((0.1, 0.0), ["stand", "stand"]), run((2.0, 0.0), ["walk", "stand"])], (2.0, 1.0))
    assert d["left_start"] == 1 and d["walk_fraction"] == pytest.approx(0.25)
    assert d["final_distance_m"]["min"] == pytest.approx(1.0)
    assert d["final_distance_m"]["max"] == pytest.approx(np.hypot(1.9, 1.0))
    assert d["final_position_sd_m"] == pytest.approx([0.95, 0.0])


def test_orderings_by_hand():
    row = {"fae_deg": [40.0, 1.0], "te_m": [1.5, 0.1], "msd": [2.0, 0.1]}
    summary = {"Ours 25 frames": row, "transformer": {**row, "fae_deg": [50.0, 2.0], "msd": [1.0, 0.1]}}
    checks = {c["claim"]: c["holds"] for c in orderings(summary)}
    assert checks["diffusion beats the transformer baseline on FAE"] is True
    assert checks["diffusion beats the transformer baseline on MSD"] is False
    assert checks["w/o human loses tracking (higher TE than ours)"] is None


def test_rollouts_side_by_side_equal_the_rollouts_alone(trained):
    """rollouts_batched (batched plans) gives each rollout what rollout() gives it alone: model rollouts of
    different episodes, lengths and seeds, with a scripted one in the same group (not batched)."""
    import embodiments
    from autoop.data.store import Dataset
    from autoop.eval import ModelPolicy, ScriptedPolicy, rollout, rollouts_batched
    from autoop.model import load_checkpoint

    data, run = trained
    ds = Dataset.open(data)
    model = load_checkpoint(run)[0]
    episodes = [ds.episode(0), ds.episode(1), ds.episode(0)]  # the same episode twice, other seeds
    seeds = [0, 1, 2]
    robots = [embodiments.make("bdx") for _ in range(4)]
    try:
        policies = [ModelPolicy(model), ModelPolicy(model), ScriptedPolicy(), ModelPolicy(model)]
        together = rollouts_batched(robots, [*episodes, ds.episode(1)], policies, [*seeds, 3], seconds=2.5)
        alone = [rollout(robots[0], e, p, s, seconds=2.5)
                 for e, p, s in zip([*episodes, ds.episode(1)], [ModelPolicy(model), ModelPolicy(model),
                                                              ScriptedPolicy(), ModelPolicy(model)], [*seeds, 3])]
    finally:
        for r in robots:
            r.close()
    for a, b in zip(together, alone):
        assert a.modes == b.modes and a.behaviors == b.behaviors and len(a.axes) == len(b.axes)
        assert np.allclose(a.axes, b.axes, atol=1e-4) and np.allclose(a.robot_poses, b.robot_poses, atol=1e-4)
    model_stats = [r.policy_stats for r in together if r.policy == "model"]
    assert all(s["plans"] >= 5 for s in model_stats)  # 2.5 s of 25-frame windows, batched


def test_jobs_are_grouped_by_episode_in_alike_sizes_independent_of_workers():
    from autoop.errors import AutoOpError
    from autoop.eval.evaluate import EvalJob, group_jobs
    from autoop.runtime import RuntimeConfig

    rt = RuntimeConfig()
    jobs = [EvalJob(p, "bdx", e, s, None, rt) for p in ("run", SCRIPTED) for e in range(4) for s in range(11)]
    groups = group_jobs(jobs, 4)
    model = [g for g in groups if g[0].policy == "run"]
    assert sum(model, ()) == tuple(jobs[:44])  # plan order kept
    assert all(len({j.episode for j in g}) == 1 for g in model)  # the seeds of one episode
    assert [len(g) for g in model[:3]] == [4, 3, 4] and len(model) == 12  # 11 seeds: 3 groups of 3-4
    assert all(len(g) == 1 for g in groups if g[0].policy == SCRIPTED)
    assert group_jobs(jobs, 4) == groups and all(len(g) == 1 for g in group_jobs(jobs, 1))
    assert [len(g) for g in group_jobs(jobs[:12], 8)] == [6, 5, 1]  # 11 seeds of episode 0, 1 of episode 1
    asynchronous = [EvalJob("run", "bdx", 0, s, None, RuntimeConfig(asynchronous=True)) for s in range(4)]
    assert all(len(g) == 1 for g in group_jobs(asynchronous, 8))
    with pytest.raises(AutoOpError, match="--batch"):
        group_jobs(jobs, 0)


def test_evaluation_batched_or_not_agrees(trained):
    data, run = trained
    one = evaluate(data, [str(run)], ["bdx"], seeds=2, seconds=2.0, workers=1, batch=1)
    many = evaluate(data, [str(run)], ["bdx"], seeds=2, seconds=2.0, workers=1, batch=8)
    for a, b in zip(one.rows, many.rows):
        assert (a["episode"], a["seed"]) == (b["episode"], b["seed"])
        for k in ("fae_deg", "te_m", "msd", "walk_fraction"):
            assert a[k] == pytest.approx(b[k], abs=1e-3)
