"""Data-parallel training: ``torchrun --nproc_per_node=2 -m autoop train`` on CPU (gloo) writes one loadable
run from rank 0; Ctrl-C stops both ranks at one step and the same command resumes; the environment and the
batch split are checked."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from autoop.data.store import DatasetWriter
from autoop.model.checkpoint import load_checkpoint
from autoop.train.config import ConfigError, config_from_dict
from autoop.train.distributed import World, world_from_env
from autoop.train.state import RunError
from autoop.train.trainer import train
from factories import make_episode

ROOT = Path(__file__).resolve().parents[1]
SMALL = {"preset": "tiny", "batch_size": 16, "eval_every": 4, "checkpoint_every": 4, "log_every": 2,
         "val_max_windows": 32}


@pytest.fixture(scope="module")
def data(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("ddp") / "ds"
    with DatasetWriter(root) as writer:
        for i in range(4):
            writer.add(make_episode(i, n=70, mood="happy", extra={"split": "train"}))
        writer.add(make_episode(9, n=70, mood="happy", extra={"split": "test"}))
    return root


def _torchrun(data: Path, out: Path, config: dict, *more: str, popen: bool = False):
    cfg = out.parent / f"{out.name}.json"
    cfg.write_text(json.dumps(config))
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node=2",
           "-m", "autoop", "train", "--data", str(data), "--out", str(out), "--config", str(cfg), "--quiet", *more]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "PYTHONPATH": str(ROOT)}
    for k in ("WORLD_SIZE", "RANK", "LOCAL_RANK", "MASTER_ADDR", "MASTER_PORT"):
        env.pop(k, None)
    if popen:
        return subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(cmd, env=env, cwd=ROOT, capture_output=True, text=True, timeout=240, check=False)


def test_torchrun_two_processes_write_one_loadable_run(data, tmp_path):
    run = tmp_path / "ddp"
    t0 = time.perf_counter()
    p = _torchrun(data, run, SMALL, "--steps", "6")
    print(f"torchrun, 2 ranks, 6 steps: {time.perf_counter() - t0:.1f} s")
    assert p.returncode == 0, p.stderr[-3000:]
    assert p.stdout.count("trained to step 6") == 1, p.stdout  # rank 0 reports for both
    _model, info = load_checkpoint(run)
    assert info["steps"] == 6 and info["extra"]["world_size"] == 2
    history = json.loads((run / "history.json").read_text())
    assert [h["step"] for h in history["train"]] == [2, 4, 6] and [h["step"] for h in history["val"]] == [4, 6]
    assert json.loads((run / "train_state.json").read_text())["identity"]["world_size"] == 2
    # a single process is another run: refused by name, nothing written
    before = (run / "train_state.json").read_bytes()
    with pytest.raises(RunError, match="world_size 2 -> None"):
        train(data, run, config_from_dict({**SMALL, "steps": 8}), progress=False)
    assert (run / "train_state.json").read_bytes() == before


@pytest.mark.slow
def test_torchrun_ctrl_c_stops_both_ranks_and_the_same_command_resumes(data, tmp_path):
    run = tmp_path / "ddp"
    config = {**SMALL, "checkpoint_every": 2, "eval_every": 1000}
    p = _torchrun(data, run, config, "--steps", "100000", popen=True)
    try:
        deadline = time.monotonic() + 120
        while not (run / "train_state.json").exists():  # the loop is running
            assert p.poll() is None and time.monotonic() < deadline, p.communicate()[1][-3000:]
            time.sleep(0.2)
        p.send_signal(signal.SIGINT)  # what Ctrl-C sends torchrun; it passes it on to both ranks
        _, err = p.communicate(timeout=60)
    finally:
        if p.poll() is None:
            p.kill()
    assert p.returncode != 0
    assert err.count("autoop: interrupted at step") == 1, err[-3000:]
    step = json.loads((run / "train_state.json").read_text())["step"]
    assert f"interrupted at step {step};" in err  # the state of the step both ranks stopped at
    q = _torchrun(data, run, config, "--steps", str(step + 2))
    assert q.returncode == 0, q.stderr[-3000:]
    assert f"trained to step {step + 2} (resumed from step {step})" in q.stdout
    assert load_checkpoint(run)[1]["steps"] == step + 2


def test_world_from_env_and_the_batch_split():
    assert world_from_env({}) == World(0, 1, 0) and not world_from_env({}).distributed
    w = world_from_env({"WORLD_SIZE": "4", "RANK": "3", "LOCAL_RANK": "1"})
    assert (w.rank, w.size, w.local_rank, w.main) == (3, 4, 1, False)
    assert [World(r, 4).share(32) for r in range(4)] == [slice(0, 8), slice(8, 16), slice(16, 24), slice(24, 32)]
    with pytest.raises(ConfigError, match="batch of 30 windows does not split evenly over WORLD_SIZE=4"):
        w.share(30)
    with pytest.raises(ConfigError, match=r"batch of 93 windows \(the training set has only 93 windows\)"):
        World(0, 2).share(93, 93)
    with pytest.raises(ConfigError, match=r"RANK=2 is outside 0..1"):
        world_from_env({"WORLD_SIZE": "2", "RANK": "2"})
    with pytest.raises(ConfigError, match="WORLD_SIZE='two' is not an integer"):
        world_from_env({"WORLD_SIZE": "two"})


def test_world_size_without_torchrun_is_refused(data, tmp_path, monkeypatch):
    monkeypatch.setenv("WORLD_SIZE", "2")
    monkeypatch.setenv("RANK", "0")
    monkeypatch.delenv("MASTER_ADDR", raising=False)
    monkeypatch.delenv("MASTER_PORT", raising=False)
    with pytest.raises(ConfigError, match="MASTER_ADDR and MASTER_PORT unset: start distributed training with "
                                          "torchrun"):
        train(data, tmp_path / "run", config_from_dict({**SMALL, "steps": 2}), progress=False)
    assert not (tmp_path / "run").exists()
