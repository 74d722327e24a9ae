"""Closed-loop collection: round trip through the loader, reproducible split, resume after an interrupt."""

from __future__ import annotations

import json

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.data.store import Dataset
from autoop.errors import AutoOpError
from autoop.hri.collect import (
    MIN_EPISODE_SECONDS,
    CollectConfig,
    Kept,
    collect,
    parse_minutes,
    plan_jobs,
    plan_top_up,
)

TINY = CollectConfig({"default": 0.2, "angry": 0.1, "sad": 0.1, "shy": 0.1, "happy": 0.1}, seed=5, episode_seconds=6.0)


def test_plan_is_reproducible_and_split_75_25():
    a, b = plan_jobs(TINY), plan_jobs(TINY)
    assert a == b
    assert [j.mood for j in a].count("default") == 2
    assert sum(j.seconds for j in a if j.mood == "default") == pytest.approx(12.0)
    big = CollectConfig({"default": 8, "angry": 6}, seed=1)
    jobs = plan_jobs(big)
    test = [j for j in jobs if j.split == "test"]
    assert len(test) == pytest.approx(0.25 * len(jobs), abs=1)
    assert {j.split for j in jobs if j.mood == "angry"} == {"train", "test"}
    other = plan_jobs(CollectConfig({"default": 8, "angry": 6}, seed=2))
    assert [j.split for j in jobs] != [j.split for j in other]


def test_top_up_replaces_what_falls_cut_short_in_the_same_mood_and_split():
    cfg = CollectConfig({"default": 3, "sad": 2}, seed=3, episode_seconds=60.0)
    jobs = plan_jobs(cfg)
    kept = {j.index: Kept(j.mood, j.split, j.seconds) for j in jobs}
    assert plan_top_up(cfg, 1, len(jobs), kept) == []  # nothing short: no top-up
    fallen = next(j for j in jobs if j.mood == "sad")
    kept[fallen.index] = Kept("sad", fallen.split, 22.5)  # this one fell after 22.5 s
    tiny = next(j for j in jobs if j.mood == "default")
    kept[tiny.index] = Kept("default", tiny.split, tiny.seconds - 0.5 * MIN_EPISODE_SECONDS)  # too little to redo
    top = plan_top_up(cfg, 1, len(jobs), kept)
    assert [(j.mood, j.split, j.seconds, j.top_up) for j in top] == [("sad", fallen.split, 37.5, 1)]
    assert top[0].index == len(jobs) and top[0].seed not in {j.seed for j in jobs}
    assert plan_top_up(cfg, 1, len(jobs), kept) == top  # deterministic
    assert plan_top_up(cfg, 2, len(jobs), kept)[0].seed != top[0].seed  # a new round draws new seeds
    kept[fallen.index] = Kept("sad", fallen.split, 0.0)
    kept[len(jobs)] = Kept("sad", fallen.split, 30.0, top_up=1)  # the replacement fell too, after 30 s
    again = plan_top_up(cfg, 2, len(jobs) + 1, kept)
    assert [(j.seconds, j.split) for j in again] == [(30.0, fallen.split)]


def test_minutes_parsing_and_bad_input():
    assert parse_minutes("default=8, angry=6") == {"default": 8.0, "angry": 6.0}
    with pytest.raises(AutoOpError, match="expected mood=minutes"):
        parse_minutes("default8")
    with pytest.raises(AutoOpError, match="default given twice"):
        parse_minutes("default=0.5,default=1")
    with pytest.raises(AutoOpError, match="unknown mood 'grumpy'"):
        CollectConfig({"grumpy": 1.0})
    for bad, match in (({"episode_seconds": float("nan")}, "episode_seconds must be a number"),
                       ({"episode_seconds": -3.0}, "episode_seconds must be a number"),
                       ({"participants": 0}, "participants must be a positive integer"),
                       ({"seed": -1}, "seed must be a non-negative integer"),
                       ({"test_fraction": 1.5}, "test_fraction must lie in")):
        with pytest.raises(AutoOpError, match=match):
            CollectConfig({"default": 1.0}, **bad)


def test_an_unknown_robot_is_refused_before_anything_is_written(tmp_path, capsys):
    from autoop.cli.main import main

    out = tmp_path / "X"
    code = main(["data", "collect", "--out", str(out), "--minutes", "default=0.5", "--episode-seconds", "15",
                 "--seed", "1", "--embodiment", "nao", "--workers", "2"])
    assert code != 0
    err = capsys.readouterr().err
    assert "nao" in err and "bdx" in err  # the unknown name and the known ones
    assert not out.exists()  # no X/meta left behind


def test_collection_round_trips_and_resumes(tmp_path):
    out = tmp_path / "ds"

    def interrupt_after_two(results, total):
        for k, r in enumerate(results):
            if k == 2:
                raise KeyboardInterrupt
            yield r

    with pytest.raises(KeyboardInterrupt):
        collect(out, TINY, workers=1, progress=interrupt_after_two)
    partial = Dataset.open(out)
    assert len(partial) == 2  # finished episodes survived the interrupt
    report = collect(out, TINY, workers=1)
    assert report.already_done == 2 and report.collected == len(plan_jobs(TINY)) - 2
    assert report.top_up_episodes == 0 and report.short_seconds == {}  # no falls in these short episodes
    ds = Dataset.open(out)
    jobs = sorted(int(e.meta.extra["job"]) for e in ds.episodes)
    assert jobs == list(range(len(plan_jobs(TINY))))  # every job once, none twice
    for i, e in enumerate(ds.episodes):
        ep = ds.episode(i)
        assert ep.meta.source == "sim" and ep.meta.operator == f"scripted-{ep.meta.mood}"
        assert ep.meta.extra["split"] in ("train", "test") and ep.meta.participant.startswith("p")
        assert np.isfinite(ep.robot_pose).all() and ep.robot_pose[:, 2].min() > 0.2  # from the simulation
        assert not ep.meta.extra["fell"] or len(ep) < e.meta.extra["planned_seconds"] * 50
    with pytest.raises(AutoOpError, match="another collection"):
        collect(out, CollectConfig({"default": 0.2}, seed=6, episode_seconds=6.0), workers=1)


def test_parallel_workers_write_the_episodes_in_the_plans_order(tmp_path):
    # job 0 (10 s) finishes after job 1 (5 s) on two workers; the dataset must not depend on which came first
    cfg = CollectConfig({"default": 0.25}, seed=5, episode_seconds=10.0)
    assert [j.seconds for j in plan_jobs(cfg)] == [10.0, 5.0]
    collect(tmp_path / "two", cfg, workers=2)
    collect(tmp_path / "one", cfg, workers=1)
    two, one = Dataset.open(tmp_path / "two"), Dataset.open(tmp_path / "one")
    assert [int(e.meta.extra["job"]) for e in two.episodes] == [0, 1]
    for i in range(len(one)):
        np.testing.assert_array_equal(two.episode(i).human_pose, one.episode(i).human_pose)
        np.testing.assert_array_equal(two.episode(i).robot_pose, one.episode(i).robot_pose)


def test_an_import_does_not_lock_a_dataset_out_of_its_collection(tmp_path, capsys):
    """Issue 21, item 5: a CSV log imported into a collected dataset made the resumed collection refuse it as
    "episodes of another collection"; the import is part of no collection and is kept as it is."""
    from pathlib import Path

    out = tmp_path / "ds"
    cfg = CollectConfig({"default": 0.2}, seed=5, episode_seconds=6.0, top_up_rounds=0)

    def stop_after_one(results, total):
        for k, r in enumerate(results):
            if k == 1:
                raise KeyboardInterrupt
            yield r

    with pytest.raises(KeyboardInterrupt):
        collect(out, cfg, workers=1, progress=stop_after_one)
    example = Path(__file__).resolve().parents[1] / "docs" / "examples" / "session.csv"
    assert main(["data", "import", str(example), str(out)]) == 0
    report = collect(out, cfg, workers=1)  # resumes: refused before the fix
    assert report.already_done == 1 and report.collected == len(plan_jobs(cfg)) - 1
    ds = Dataset.open(out)
    assert [e.meta.source for e in ds.episodes] == ["sim", "csv:session.csv"] + ["sim"] * (len(plan_jobs(cfg)) - 1)
    assert collect(out, cfg, workers=1).collected == 0  # done, the import still in place
    with pytest.raises(AutoOpError, match="another collection"):  # another collection is still refused
        collect(out, CollectConfig({"default": 0.2}, seed=6, episode_seconds=6.0), workers=1)


def test_cli_collect_and_info_and_plot(tmp_path, capsys):
    out = tmp_path / "ds"
    code = main(["data", "collect", "--out", str(out), "--minutes", "default=0.1,sad=0.1", "--episode-seconds", "6",
                 "--seed", "2", "--workers", "1", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert report["collected"] == 2
    assert main(["data", "info", str(out), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["episodes"] == 2 and info["fps"] == 50 and "falls" in info
    assert main(["data", "plot", str(out), "--out", str(tmp_path / "plots"), "--json"]) == 0
    plots = json.loads(capsys.readouterr().out)
    assert {p.split("/")[-1] for p in plots["files"]} == {"trajectories.png", "channels.png", "behaviors.png",
                                                            "distance.png", "facing.png"}
    assert set(plots["moods"]) == {"default", "sad"}
    for f in plots["files"]:
        assert (tmp_path / "plots" / f.split("/")[-1]).stat().st_size > 1000
