"""Sweep backends (autoop.scale): the same tiny evaluation sweep in this process, in a spawn process pool and
as Ray tasks on a local Ray gives the same rows; refusals of bad backends and of a missing Ray."""

from __future__ import annotations

import json
import operator
import sys
import time
from pathlib import Path

import pytest

from autoop.cli.main import main
from autoop.data.store import DatasetWriter
from autoop.errors import AutoOpError
from autoop.eval.evaluate import SCRIPTED, evaluate
from autoop.scale import Backend, check, imap_unordered, in_order
from factories import make_episode

#: Row fields fixed by the job's seeds (the others are wall-clock measurements).
DETERMINISTIC = ("policy", "embodiment", "episode", "seed", "mood", "seconds", "fall_time", "fae_deg", "te_m",
                 "msd", "fell", "behaviors_per_min", "mode_switches_per_min", "walk_fraction", "untracked_fraction")
TIMING = ("policy_ms_per_tick", "real_time_factor")


@pytest.fixture(scope="module")
def sweep(tmp_path_factory) -> tuple[Path, Path]:
    """A five-episode dataset (one test episode) and a tiny model trained on it for a few steps."""
    root = tmp_path_factory.mktemp("scale")
    data = root / "ds"
    with DatasetWriter(data) as writer:
        for i in range(4):
            writer.add(make_episode(i, n=90, mood="happy", extra={"split": "train"}))
        writer.add(make_episode(9, n=90, mood="happy", extra={"split": "test"}))
    run = root / "run"
    assert main(["train", "--data", str(data), "--out", str(run), "--config", "tiny", "--steps", "4",
                 "--quiet", "--threads", "1"]) == 0
    return data, run


@pytest.fixture(scope="module")
def local_ray():
    """A local one-CPU Ray for this module (Ray's local mode is gone since Ray 2.x: real worker processes)."""
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=1, include_dashboard=False)
    yield ray
    ray.shutdown()


def _rows(report) -> list[dict]:
    return [{k: r[k] for k in DETERMINISTIC} for r in report.rows]


def _summary(report) -> dict:
    return {p: {e: {m: {k: v for k, v in s.items() if k not in TIMING} for m, s in per_mood.items()}
                for e, per_mood in per_emb.items()} for p, per_emb in report.summary.items()}


def test_backends_give_identical_sweeps(sweep, local_ray):
    data, run = sweep
    kw = dict(policies=[str(run), SCRIPTED], embodiments=["bdx"], moods=["happy"], seeds=2, seconds=1.0)
    times = {}
    reports = {}
    for name, workers, backend in (("in-process", 1, None), ("process pool", 2, Backend("process")),
                                   ("ray", None, Backend("ray"))):
        t0 = time.perf_counter()
        reports[name] = evaluate(data, workers=workers, backend=backend, keep_rollouts=True, **kw)
        times[name] = time.perf_counter() - t0
    print("sweep seconds:", {k: round(v, 1) for k, v in times.items()})
    ref = reports["in-process"]
    assert len(ref.rows) == 4  # 2 policies x 1 test episode x 2 seeds
    for name, rep in reports.items():
        assert _rows(rep) == _rows(ref), name
        assert _summary(rep) == _summary(ref), name
        # the seed-0 trajectories came back from the workers too, frame for frame
        for a, b in zip(rep.rollouts(), ref.rollouts(), strict=True):
            assert (a.robot_poses == b.robot_poses).all() and (a.axes == b.axes).all(), name


def test_eval_cli_with_ray_backend_matches_process(sweep, local_ray, capsys):
    data, run = sweep
    args = ["eval", "--checkpoint", str(run), "--data", str(data), "--mood", "happy", "--seeds", "1",
            "--seconds", "1", "--json"]
    assert main([*args, "--workers", "1"]) == 0
    by_process = json.loads(capsys.readouterr().out)
    assert main([*args, "--backend", "ray"]) == 0  # reuses the Ray this process is connected to
    by_ray = json.loads(capsys.readouterr().out)
    strip = lambda doc: [{k: r[k] for k in DETERMINISTIC} for r in doc["rollouts"]]  # noqa: E731
    assert strip(by_ray) == strip(by_process) and len(strip(by_ray)) == 2


def test_imap_unordered_runs_every_item_on_both_backends(local_ray):
    items, want = list(range(7)), sorted(-i for i in range(7))
    assert sorted(imap_unordered(operator.neg, items, workers=2)) == want
    assert sorted(imap_unordered(operator.neg, items, backend=Backend("ray"))) == want
    assert sorted(imap_unordered(operator.neg, items, workers=2, backend=Backend("ray"))) == want  # 2 in flight
    assert list(imap_unordered(operator.neg, [], backend=Backend("ray"))) == []


def test_bad_backends_are_refused(sweep, capsys):
    with pytest.raises(AutoOpError, match="unknown backend 'slurm'; choose one of: process, ray"):
        Backend("slurm")
    with pytest.raises(AutoOpError, match="needs the ray backend"):
        Backend("process", "auto")
    data, _ = sweep
    assert main(["eval", "--data", str(data), "--ray-address", "auto"]) == 2
    assert "--ray-address needs --backend ray" in capsys.readouterr().err
    assert main(["eval", "--data", str(data), "--backend", "dask"]) == 2  # refused by the argument layer
    assert "invalid choice: 'dask'" in capsys.readouterr().err


def test_missing_ray_is_a_clear_error(sweep, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)  # `import ray` fails as where it is not installed
    with pytest.raises(AutoOpError, match=r"needs Ray, which is not installed: pip install 'autoop\[ray\]'"):
        check(Backend("ray"))
    data, run = sweep
    assert main(["eval", "--checkpoint", str(run), "--data", str(data), "--backend", "ray"]) == 2
    assert "pip install 'autoop[ray]'" in capsys.readouterr().err


def test_in_order_gives_results_back_in_the_plans_order_as_soon_as_it_can():
    seen = []

    def finished(keys):
        for k in keys:
            seen.append(k)
            yield {"job": k}

    out = in_order(finished([2, 0, 1, 4, 3]), [0, 1, 2, 3, 4], key=lambda r: r["job"])
    first = next(out)
    assert first == {"job": 0} and seen == [2, 0]  # 0 is given as soon as it is there, not at the end
    assert [r["job"] for r in out] == [1, 2, 3, 4]
    with pytest.raises(AutoOpError, match=r"1 job.*gave no result, the first 3"):
        list(in_order(finished([0, 2, 1]), [0, 1, 2, 3], key=lambda r: r["job"]))
    with pytest.raises(ValueError, match="job 9, which is not in the order"):
        list(in_order(finished([9]), [0], key=lambda r: r["job"]))
    with pytest.raises(ValueError, match="twice"):
        list(in_order(finished([]), [0, 0], key=lambda r: r["job"]))
