"""Faults injected into the real runtime, the real MuJoCo closed loop and real files (docs/robustness.md).

Nothing here mocks the simulator or the model: the robot is ``bdx`` in MuJoCo, the model a tiny untrained
:class:`~autoop.model.CommandModel` (tests/model_factories.py) whose ``predict`` is at most wrapped to
record its inputs or to be late; files are written by the real writers and then damaged on disk.
"""

from __future__ import annotations

import json
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import torch

import embodiments
from autoop.data.episode import Episode, EpisodeMeta, grid_times
from autoop.eval.rollout import ModelPolicy, rollout
from autoop.model.inputs import human_rows
from autoop.runtime import RuntimeConfig, StreamingPredictor
from interface import (
    HIGH,
    LOW,
    MODES,
    NEUTRAL,
    CommandBatch,
    CommandFrame,
    SafetyConfig,
    quat_from_yaw,
)
from interface.channels import channel_index
from interface.safety import WALK_CHANNELS, ticks_to_stand
from interface.timing import DT
from model_factories import make_model, one_thread  # noqa: F401  (fixture)


def _pose(x, y, z, yaw):
    return np.concatenate([[x, y, z], quat_from_yaw(yaw)])


class _Inputs:
    """A spy on ``model.predict``: records the tick and the human rows ``(M, 8)`` of every plan, then runs
    the real one. ``ticks()`` says which tick the runtime is on."""

    def __init__(self, model, ticks):
        self.plans: list[tuple[int, np.ndarray]] = []
        predict = model.predict

        def spy(human, past, mood, **kw):
            self.plans.append((ticks(), human[0].numpy().copy()))
            return predict(human, past, mood, **kw)

        model.predict = spy


@pytest.fixture(scope="module")
def bdx():
    robot = embodiments.make("bdx")
    yield robot
    robot.close()


def _valid(frame) -> bool:
    return (isinstance(frame, CommandFrame) and np.isfinite(frame.axes).all() and np.all(frame.axes >= LOW)
            and np.all(frame.axes <= HIGH) and frame.mode in MODES)


# ------------------------------------------------------------------------------------------ tracking loss


LOST = [None, np.full(7, np.nan), np.r_[2.0, 0.5, 1.7, np.nan, 0.0, 0.0, 1.0], np.full(7, np.inf), np.zeros(5),
        np.r_[2.0, 0.5, 1.7, 0.0, 0.0, 0.0, 3.0], "junk"]  # missing, NaN, part NaN, inf, wrong shape, non-unit, junk


def test_runtime_holds_the_last_pose_untracked_through_missing_and_nan_frames_and_resumes():
    """1 s of lost frames (None, NaN, inf, wrong shape, non-unit quaternion, junk) between two tracked people:
    every tick still gives a valid command from the model; it sees the last tracked pose flagged untracked
    (what the recordings hold there), and the new pose, tracked, as soon as tracking returns."""
    model = make_model(seed=1)
    cfg = RuntimeConfig(replan_every=5, seed=2)
    rt = StreamingPredictor(model, "default", cfg)
    seen = _Inputs(model, lambda: rt.stats.ticks)
    robot = _pose(0.0, 0.0, 0.38, 0.2)
    a, b = _pose(2.0, 0.5, 1.7, np.pi), _pose(-1.0, 1.5, 1.6, 0.0)
    frames = []
    for j in range(120):
        human = a if j < 30 else LOST[j % len(LOST)] if j < 80 else b
        frames.append(rt.step(j * DT, robot, human))
    assert all(_valid(f) for f in frames)
    s = rt.stats
    assert s.untracked == 50 and s.bad_human == sum(1 for j in range(30, 80) if LOST[j % len(LOST)] is not None)
    assert s.untracked_stand_ticks == 0 and [t for t, _ in seen.plans] == list(range(0, 120, 5))  # 1 s: the model
    held, back = human_rows(a, robot, False), human_rows(b, robot, True)
    for tick, rows in seen.plans:  # made from ticks tick - 15 .. tick - 1
        for r, k in zip(rows, range(tick - 15, tick)):
            if 30 <= k < 80:
                assert np.allclose(r, held, atol=1e-6), (tick, k)  # the last tracked pose, tracked = 0
            elif k >= 80:
                assert np.allclose(r, back, atol=1e-6), (tick, k)  # resumed: the new pose, tracked = 1


def _forced_walk(model):
    """Make the mode head choose walk with near certainty (so that a stand is the runtime's doing)."""
    with torch.no_grad():
        model.network.mode_head.weight.zero_()
        model.network.mode_head.bias.fill_(-10.0)
        model.network.mode_head.bias[MODES.index("walk")] = 10.0
    return model


def test_runtime_sends_the_safe_stand_after_1_s_without_tracking_and_resumes_with_a_fresh_plan():
    """3 s lost: for its first second the model drives on (the held pose, flagged); from then on the runtime
    sends the safe stand itself, every tick, and plans nothing; the first tracked frame starts a fresh plan
    and the model drives again (its next plan sees the person). ``untracked_stand_after=None``: never."""
    model = _forced_walk(make_model(seed=1))
    rt = StreamingPredictor(model, "default", RuntimeConfig(seed=2))
    seen = _Inputs(model, lambda: rt.stats.ticks)
    robot, a, b = _pose(0.0, 0.0, 0.38, 0.2), _pose(2.0, 0.5, 1.7, np.pi), _pose(-1.0, 1.5, 1.6, 0.0)
    humans = [a] * 30 + [LOST[j % len(LOST)] for j in range(150)] + [b] * 60
    frames = [rt.step(j * DT, robot, h) for j, h in enumerate(humans)]
    assert all(_valid(f) for f in frames)
    # lost at tick 30; more than 1 s (50 ticks) lost from tick 80 on
    assert all(f.mode == "walk" for f in frames[:80])
    assert all(np.array_equal(f.axes, NEUTRAL) and f.mode == "stand" and f.behavior is None for f in frames[80:180])
    assert rt.stats.untracked_stand_ticks == 100
    assert [t for t, _ in seen.plans] == [0, 25, 50, 75, 180, 205, 230]  # none while standing; fresh at 180
    assert all(f.mode == "walk" for f in frames[180:])
    assert seen.plans[5][1][-1][7] == 1.0 and np.allclose(seen.plans[5][1][-1], human_rows(b, robot, True), atol=1e-6)
    never = StreamingPredictor(_forced_walk(make_model(seed=1)), "default",
                               RuntimeConfig(seed=2, untracked_stand_after=None))
    assert all(never.step(j * DT, robot, h).mode == "walk" for j, h in enumerate(humans))
    with pytest.raises(ValueError, match="untracked_stand_after"):
        RuntimeConfig(untracked_stand_after=-1.0)


def _leaving_episode(volume, seconds: float = 8.0) -> Episode:
    """The person stands 2 m ahead of the robot, walks out of the capture volume (x > 3 m), waits outside,
    and comes back in to another place: recorded as mocap does, the untracked frames hold the last tracked
    pose."""
    n = int(round(seconds / DT))
    t = np.arange(n) * DT
    keys_t = [0.0, 1.5, 3.0, 4.5, 6.0, seconds]
    keys_x = [2.0, 2.0, 4.5, 4.5, 1.5, 1.5]
    keys_y = [0.0, 0.0, 0.0, 0.0, 1.0, 1.0]
    x, y = np.interp(t, keys_t, keys_x), np.interp(t, keys_t, keys_y)
    human = np.stack([_pose(xi, yi, 1.7, np.arctan2(-yi, -xi)) for xi, yi in zip(x, y)])
    tracked = np.array([volume.contains(p[:2]) for p in human])
    for k in range(1, n):
        if not tracked[k]:
            human[k] = human[k - 1]
    robot = np.tile(_pose(0.0, 0.0, 0.0, 0.0), (n, 1))
    commands = CommandBatch(grid_times(0.0, n), np.tile(NEUTRAL, (n, 1)), np.ones(n, np.int8), np.zeros(n, np.int16))
    return Episode(EpisodeMeta("default", embodiment="bdx", source="test"), human, robot, tracked, commands)


class _MocapDropouts(ModelPolicy):
    """The model through the runtime, with the mocap losing frames: NaN poses on ``drop`` ticks."""

    def __init__(self, model, drop: set[int], runtime=None):
        super().__init__(model, runtime)
        self.drop = drop

    def act(self, t, robot_pose, human_pose, obs):
        k = int(round(t / DT))
        if k in self.drop and human_pose is not None:
            human_pose = np.full(7, np.nan)
        return super().act(t, robot_pose, human_pose, obs)


def test_closed_loop_on_bdx_person_leaves_the_volume_and_mocap_drops_frames(bdx):
    """The real closed loop: the mocap drops a 0.5 s burst and single frames (NaN), and the person leaves the
    capture volume for about 3 s. The robot keeps getting valid commands and stays up; through the dropouts
    and the first second away the model drives on the held pose, flagged untracked; then the runtime stands
    the robot (neutral, stand mode) until the person is back, when the model drives again and sees their
    pose relative to the simulated robot."""
    episode = _leaving_episode(bdx.scene_config.capture_volume)
    away = ~episode.human_tracked
    first, last = int(np.flatnonzero(away)[0]), int(np.flatnonzero(away)[-1])
    assert 120 < away.sum() < 180 and away.sum() == last - first + 1 and first > 75 and last < len(away) - 100
    drop = set(range(20, 45)) | set(range(last + 30, len(away), 7))  # while tracked
    model = make_model(seed=0)
    policy = _MocapDropouts(model, drop, RuntimeConfig(replan_every=5))
    seen = _Inputs(model, lambda: policy.predictor.stats.ticks)
    r = rollout(bdx, episode, policy, seed=0)
    assert not r.fell and len(r.axes) == len(episode)
    assert np.isfinite(r.axes).all() and np.all(r.axes >= LOW) and np.all(r.axes <= HIGH)
    stats = policy.stats
    assert stats["bad_human"] == len(drop) and stats["untracked"] == away.sum() + len(drop)
    assert np.array_equal(r.tracked, episode.human_tracked)
    standing = range(first + 50, last + 1)  # more than 1 s away
    assert stats["untracked_stand_ticks"] == len(standing)
    assert np.all(r.axes[standing] == NEUTRAL) and {r.modes[k] for k in standing} == {"stand"}
    moved = np.linalg.norm(r.robot_poses[last, :2] - r.robot_poses[last - 25, :2])
    assert moved < 0.05  # the robot stands still by the time the person comes back
    lost = away.copy()
    lost[sorted(drop)] = True
    held = r.human_poses.copy()  # what the runtime holds: the last pose it was given and found good
    for k in np.flatnonzero(lost):
        held[k] = held[k - 1]
    assert not any(first + 50 < t <= last for t, _ in seen.plans)  # no plans while standing
    for tick, rows in seen.plans:
        if tick > 0:  # the newest frame the plan saw, relative to the simulated robot then
            want = human_rows(held[tick - 1], r.robot_poses[tick - 1], not lost[tick - 1])
            assert np.allclose(rows[-1], want, atol=1e-4), tick
    assert sum(1 for t, rows in seen.plans if t > last + 1 and rows[-1][7] == 1.0) > 10  # resumed


# ------------------------------------------------------------------------------------------ model latency


def test_late_model_in_the_closed_loop_plan_runs_out_then_the_safety_layer_stands_the_robot(bdx):
    """Asynchronous runtime on bdx; after its first plan the model stops answering (a 30 s hang, released at
    the end). The 50 Hz step never waits for it; the current plan runs to its end exactly as planned; then the
    runtime sends nothing and the adapter's safety layer holds for its dead-man timeout, ramps every channel
    to neutral under the slew limits (walking channels first, then the stand) and stands the robot; once the
    model answers again, commands resume."""
    model = _forced_walk(make_model(seed=0))
    predict, release, calls = model.predict, threading.Event(), []

    def late_after_the_first(*a, **k):
        calls.append(time.perf_counter())
        if len(calls) > 1:
            release.wait(timeout=30.0)  # injected latency: 1500 ticks
        return predict(*a, **k)

    model.predict = late_after_the_first
    reference = StreamingPredictor(_forced_walk(make_model(seed=0)), "default", RuntimeConfig(seed=0))  # same plan 1
    rt = StreamingPredictor(model, "default", RuntimeConfig(asynchronous=True, seed=0))
    human = _pose(2.0, 0.0, 1.7, np.pi)
    obs = bdx.reset(0)
    bdx.set_human(human)
    sent, applied, robot_modes, step_s = [], [], [], []
    try:
        for k in range(200):
            if k == 130:
                release.set()  # the model answers again
            t0 = time.perf_counter()
            frame = rt.step(k * DT, obs.root_pose, human)
            step_s.append(time.perf_counter() - t0)
            if k < 25:  # the first plan runs to its end, frame for frame, while the second one is late
                ref = reference.step(k * DT, obs.root_pose, human)
                assert frame is not None and np.array_equal(frame.axes, ref.axes) and frame.mode == ref.mode == "walk"
            sent.append(frame)
            applied.append(bdx.apply(frame))
            obs = bdx.step()
            robot_modes.append(obs.mode)
            assert not obs.fallen
            if k >= 130:
                time.sleep(0.002)  # a little wall time for the planning thread between ticks
    finally:
        release.set()
        rt.close()
    hung = step_s[20:130]  # the late request went out at tick 20 (lead 5 frames)
    assert max(hung) < 0.25 and float(np.median(hung)) < 0.005  # never waited for the 30 s model
    assert all(f is None for f in sent[25:130]) and rt.stats.no_command_ticks >= 105
    out = np.stack([a.frame.axes for a in applied])
    modes = [a.frame.mode for a in applied]
    assert np.all(np.abs(np.diff(out, axis=0)) <= SafetyConfig().rates() * DT + 1e-9)  # slew-limited throughout
    # the dead-man timeout: the last command (tick 24) is held, the output still easing toward it, in walk
    timeout = int(np.ceil(SafetyConfig().deadman_timeout / DT))
    last = sent[24].axes
    for k in range(25, 25 + timeout - 1):
        assert not applied[k].safety.deadman and modes[k] == "walk"
        assert np.all(np.abs(out[k] - last) <= np.abs(out[k - 1] - last) + 1e-12)
    assert all(a.safety.deadman for a in applied[25 + timeout:130])
    # then the ramp: walking channels to zero while walking, then the stand; every channel neutral in time
    walk = [channel_index(c) for c in WALK_CHANNELS]
    first_stand = modes.index("stand")
    assert set(modes[:first_stand]) == {"walk"} and set(modes[first_stand:130]) == {"stand"}
    assert np.all(np.abs(out[first_stand, walk]) <= SafetyConfig().stand_tolerance)
    standing = 24 + ticks_to_stand()  # a bound from any start (every channel at full scale)
    assert standing < 130 and np.array_equal(out[standing:130], np.tile(NEUTRAL, (130 - standing, 1)))
    assert robot_modes[129] == "stand"  # the controller stood the robot
    assert any(f is not None for f in sent[150:]) and not applied[-1].safety.deadman  # resumed


# ------------------------------------------------------------------------------------------ robot falls


class _PushedBdx(embodiments.Bdx):
    """bdx, pushed over in MuJoCo (150 N forward on the torso for 0.2 s from t = 0.5 s) in the rollouts
    that start at x > 4 m; the others are left alone."""

    name = "bdx_pushed"

    def reset(self, seed=0, root_pose=None, human_pose=None):
        self._push = root_pose is not None and float(root_pose[0]) > 4.0
        return super().reset(seed, root_pose, human_pose)

    def step(self):
        on = self._push and 0.5 <= self.t < 0.7
        self.data.xfrc_applied[self._root, :3] = (150.0, 0.0, 0.0) if on else (0.0, 0.0, 0.0)
        return super().step()


@pytest.fixture
def pushed_bdx():
    embodiments.REGISTRY.register(_PushedBdx)
    yield _PushedBdx.name
    embodiments.REGISTRY._classes.pop(_PushedBdx.name, None)  # other tests list every registered robot


def _still_person_episode(seconds: float, start_x: float) -> Episode:
    n = int(round(seconds / DT))
    human = np.tile(_pose(start_x + 2.0, 0.0, 1.7, np.pi), (n, 1))
    robot = np.tile(_pose(start_x, 0.0, 0.0, 0.0), (n, 1))
    commands = CommandBatch(grid_times(0.0, n), np.tile(NEUTRAL, (n, 1)), np.ones(n, np.int8), np.zeros(n, np.int16))
    return Episode(EpisodeMeta("default", embodiment="bdx", source="test", extra={"split": "test"}), human, robot,
                   np.ones(n, dtype=bool), commands)


def test_a_pushed_robot_falls_and_is_flagged_and_counted_not_averaged_in(pushed_bdx, tmp_path, capsys):
    """Two test episodes through `autoop eval`: the robot is pushed over in MuJoCo in the second. The fall is
    detected, the rollout stops there and its row says so; the summary's `fell` is the fraction of rollouts
    (1 of 2), not a length-weighted average in which a rollout cut short by its fall all but disappears, and
    `falls` counts it; the table says which rollout fell and when."""
    from autoop.cli.main import main
    from autoop.data.store import append_episodes

    data = tmp_path / "ds"
    append_episodes(data, [_still_person_episode(10.0, 0.0), _still_person_episode(4.0, 6.0)])
    args = ["eval", "--data", str(data), "--embodiment", pushed_bdx, "--seeds", "1", "--workers", "1"]
    assert main(args + ["--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    rows = {r["episode"]: r for r in doc["rollouts"]}
    assert rows[0]["fell"] == 0.0 and rows[0]["fall_time"] is None and rows[0]["seconds"] == pytest.approx(10.0)
    assert rows[1]["fell"] == 1.0 and 0.5 < rows[1]["fall_time"] < 2.5
    assert rows[1]["seconds"] == pytest.approx(rows[1]["fall_time"])  # the rollout stopped at the fall
    s = doc["summary"]["scripted"][pushed_bdx]["default"]
    assert s["fell"] == [0.5, 0.0] and s["falls"] == [1.0, 0.0] and s["rollouts"] == [2.0, 0.0]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "0.50" in out and f"1 of 2 rollouts fell: scripted on {pushed_bdx}, episode 1, seed 0, at" in out


class _PushedAt3s(embodiments.Bdx):
    """bdx pushed over in MuJoCo 3 s into every episode (150 N forward on the torso for 0.2 s)."""

    name = "bdx_pushed_at_3s"

    def step(self):
        on = 3.0 <= self.t < 3.2
        self.data.xfrc_applied[self._root, :3] = (150.0, 0.0, 0.0) if on else (0.0, 0.0, 0.0)
        return super().step()


def test_a_robot_falling_during_collection_ends_its_episode_flagged_and_the_seconds_are_topped_up(tmp_path):
    """Simulated collection on a robot that is pushed over 3 s into every episode: each fall ends its
    episode (the last second before it cut), the episode says so (`fell`, `fall_time`), the report lists
    every fall, a top-up round collects the missing seconds, and what is still short is reported."""
    from autoop.cli.data_cmd import dataset_summary
    from autoop.data.store import Dataset
    from autoop.hri.collect import FALL_MARGIN, CollectConfig, collect

    embodiments.REGISTRY.register(_PushedAt3s)
    try:
        cfg = CollectConfig({"default": 1 / 3}, seed=5, episode_seconds=10.0, embodiment=_PushedAt3s.name,
                            top_up_rounds=1)  # 20 s: a 10 s episode in each split
        report = collect(tmp_path / "ds", cfg, workers=1)
    finally:
        embodiments.REGISTRY._classes.pop(_PushedAt3s.name, None)
    ds = Dataset.open(tmp_path / "ds")
    assert report.collected == len(ds) == 4 and report.top_up_episodes == 2  # 2 planned, 1 replacement per split
    assert len(report.falls) == 4 and all(3.0 < f["fall_time"] < 5.0 for f in report.falls)
    assert sorted(e.meta.extra["split"] for e in ds.episodes) == ["test", "test", "train", "train"]
    for e in ds.episodes:
        assert e.meta.extra["fell"] and e.duration == pytest.approx(e.meta.extra["fall_time"] - FALL_MARGIN)
    kept = sum(e.duration for e in ds.episodes)
    assert report.short_seconds["default"] == pytest.approx(20.0 - kept)
    assert dataset_summary(ds)["falls"] == 4


# ------------------------------------------------------------------------------------------ damaged files


def _snapshot(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _damage(path: Path, how: str) -> None:
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
    elif how == "garbage":
        path.write_bytes(np.random.default_rng(0).bytes(len(data)))
    elif how == "flip":  # one byte near the end (in the weights, past any header)
        b = bytearray(data)
        b[-10] ^= 0xFF
        path.write_bytes(bytes(b))
    else:
        raise ValueError(how)


SMALL_TRAIN = {"preset": "tiny", "batch_size": 16, "eval_every": 4, "checkpoint_every": 4, "log_every": 2,
               "val_max_windows": 32}


def _train_dataset(root: Path) -> Path:
    from autoop.data.store import DatasetWriter
    from factories import make_episode

    with DatasetWriter(root) as writer:
        for i in range(4):
            writer.add(make_episode(i, n=70, mood="happy", extra={"split": "train"}))
        writer.add(make_episode(9, n=70, mood="happy", extra={"split": "test"}))
    return root


@pytest.fixture(scope="module")
def train_config(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("cfg") / "small.json"
    path.write_text(json.dumps(SMALL_TRAIN))
    return path


@pytest.mark.parametrize("rel,how", [
    ("data/chunk-000/file-000.parquet", "truncate"),
    ("data/chunk-000/file-000.parquet", "garbage"),
    ("meta/episodes/chunk-000/file-000.parquet", "truncate"),
    ("meta/info.json", "truncate"),
    ("meta/autoop.json", "truncate"),
])
def test_damaged_dataset_file_is_refused_naming_it_and_nothing_is_overwritten(tmp_path, train_config, capsys, rel,
                                                                               how):
    """Reading, `autoop data info`, `autoop train` and a new writer (an append, as a resumed collection
    makes) refuse a damaged dataset file naming it; no byte of the dataset changes and no run is created."""
    from autoop.cli.main import main
    from autoop.data.store import Dataset, DatasetWriter
    from autoop.errors import DatasetError

    root = _train_dataset(tmp_path / "ds")
    _damage(root / rel, how)
    before = _snapshot(root)
    bad = str(root / rel)
    with pytest.raises(DatasetError) as e:
        ds = Dataset.open(root)
        for i in range(len(ds)):
            ds.episode(i)
    assert e.value.path == bad
    assert main(["data", "info", str(root)]) == 2
    assert bad in capsys.readouterr().err
    run = tmp_path / "run"
    assert main(["train", "--data", str(root), "--out", str(run), "--config", str(train_config), "--quiet"]) == 2
    assert bad in capsys.readouterr().err and not run.exists()
    if rel.startswith("meta/"):  # the writer reads the metadata: it refuses before writing anything
        with pytest.raises(DatasetError) as e:
            DatasetWriter(root)
        assert e.value.path == bad
    assert _snapshot(root) == before
    if not rel.startswith("meta/"):  # the metadata is sound: an append goes to new files, the damaged one stays
        from factories import make_episode

        extra = make_episode(30, n=70, mood="happy", extra={"split": "train"})
        with DatasetWriter(root) as w:
            assert w.add(extra) == 5
        after = _snapshot(root)
        assert after[rel] == before[rel] and "data/chunk-000/file-001.parquet" in after
        assert all(after[k] == v for k, v in before.items() if k.startswith(("data/", "meta/episodes/")))
        assert Dataset.open(root).episode(5) == extra


def test_damaged_derived_aggregates_are_not_trusted_and_are_rewritten(tmp_path):
    """meta/stats.json and meta/tasks.parquet are derived (the per-episode stats in meta/episodes are the
    source of truth): damaged, they change nothing that is read, and the next append rewrites them."""
    from autoop.data.store import Dataset, append_episodes
    from factories import make_episode

    root = _train_dataset(tmp_path / "ds")
    good = {rel: (root / rel).read_bytes() for rel in ("meta/stats.json", "meta/tasks.parquet")}
    stats = Dataset.open(root).stats()
    for rel in good:
        _damage(root / rel, "truncate")
    ds = Dataset.open(root)
    assert ds.stats() == stats and len(list(ds)) == 5
    append_episodes(root, [make_episode(20, n=70, mood="happy", extra={"split": "train"})])
    assert json.loads((root / "meta/stats.json").read_text()) == Dataset.open(root).stats()
    assert (root / "meta/tasks.parquet").read_bytes() == good["meta/tasks.parquet"]


@pytest.fixture
def checkpoint(tmp_path) -> Path:
    from autoop.model import save_checkpoint

    return save_checkpoint(tmp_path / "ckpt", make_model(seed=3), extra={"data_fingerprint": "x", "seed": 0,
                                                                         "steps": 1})


@pytest.mark.parametrize("name,how", [
    ("model.safetensors", "truncate"), ("model.safetensors", "flip"), ("model.safetensors", "garbage"),
    ("config.json", "truncate"), ("config.json", "garbage"),
])
def test_damaged_checkpoint_is_refused_naming_the_file_before_any_rollout(checkpoint, tmp_path, capsys, name, how):
    from autoop.cli.main import main
    from autoop.data.store import append_episodes
    from autoop.errors import CheckpointError
    from autoop.model import load_checkpoint

    _damage(checkpoint / name, how)
    before = _snapshot(checkpoint)
    with pytest.raises(CheckpointError) as e:
        load_checkpoint(checkpoint)
    assert e.value.path == str(checkpoint / name)
    data = tmp_path / "ds"
    append_episodes(data, [_still_person_episode(1.0, 0.0)])
    out = tmp_path / "eval_out"
    assert main(["eval", "--checkpoint", str(checkpoint), "--data", str(data), "--workers", "1", "--out",
                 str(out)]) == 2
    assert str(checkpoint / name) in capsys.readouterr().err and not out.exists()
    assert _snapshot(checkpoint) == before


@pytest.fixture(scope="module")
def trained(tmp_path_factory, train_config) -> tuple[Path, Path]:
    """A dataset and a run trained 8 steps (states committed at 4 and 8)."""
    from autoop.cli.main import main

    base = tmp_path_factory.mktemp("trained")
    data = _train_dataset(base / "ds")
    run = base / "run"
    assert main(["train", "--data", str(data), "--out", str(run), "--config", str(train_config), "--quiet",
                 "--steps", "8"]) == 0
    return data, run


@pytest.mark.parametrize("name,how", [("train_state.safetensors", "truncate"), ("train_state.json", "truncate"),
                                      ("train_state.json", "garbage")])
def test_damaged_training_state_is_refused_on_resume_naming_it_and_nothing_is_overwritten(
        trained, train_config, tmp_path, capsys, name, how):
    import shutil

    from autoop.cli.main import main

    data, original = trained
    run = tmp_path / "run"
    shutil.copytree(original, run)
    _damage(run / name, how)
    before = _snapshot(run)
    assert main(["train", "--data", str(data), "--out", str(run), "--config", str(train_config), "--quiet",
                 "--steps", "12"]) == 2
    assert str(run / name) in capsys.readouterr().err
    assert _snapshot(run) == before


# ------------------------------------------------------------------------------------------ interrupted sessions


def _weights(run: Path) -> dict[str, torch.Tensor]:
    from safetensors.torch import load_file

    return load_file(str(run / "train_state.safetensors")) | {
        f"checkpoint/{k}": v for k, v in load_file(str(run / "model.safetensors")).items()}


@pytest.fixture(scope="module")
def straight_10(trained, tmp_path_factory) -> Path:
    """10 steps in one go: what every interrupted-and-resumed run must end with."""
    from autoop.train.config import config_from_dict
    from autoop.train.trainer import train

    data, _ = trained
    run = tmp_path_factory.mktemp("straight") / "run"
    train(data, run, config_from_dict(dict(SMALL_TRAIN, steps=10)), progress=False)
    return run


def _same_weights(a: Path, b: Path) -> None:
    wa, wb = _weights(a), _weights(b)
    assert wa.keys() == wb.keys() and all(torch.equal(wa[k], wb[k]) for k in wa)


def test_training_killed_between_checkpoints_resumes_from_the_last_one(trained, straight_10, tmp_path):
    """A crash (not Ctrl-C: nothing is saved on the way out) at step 6 loses only steps 5-6: the rerun
    starts from the state committed at step 4 and ends with the weights of the uninterrupted run."""
    from autoop.train.config import config_from_dict
    from autoop.train.trainer import train

    data, _ = trained
    run = tmp_path / "run"
    config = config_from_dict(dict(SMALL_TRAIN, steps=10))

    def crash(step, losses):
        if step == 6:
            raise RuntimeError("power cut")

    with pytest.raises(RuntimeError, match="power cut"):
        train(data, run, config, progress=False, on_step=crash)
    result = train(data, run, config, progress=False)
    assert result.start_step == 4 and result.step == 10
    _same_weights(run, straight_10)


@pytest.mark.parametrize("window", ["before the commit record", "after the commit record"])
def test_training_killed_inside_a_state_save_resumes(trained, straight_10, tmp_path, monkeypatch, window):
    """A crash in the middle of saving the training state at step 8 (its tensors written, its commit record
    train_state.json not yet, or written but the save not finished) must not cost the run: the rerun resumes
    from the last complete state and ends with the weights of the uninterrupted run."""
    import os

    from autoop.train import state
    from autoop.train.config import config_from_dict
    from autoop.train.trainer import train

    data, _ = trained
    run = tmp_path / "run"
    config = config_from_dict(dict(SMALL_TRAIN, steps=10))
    saves = []
    real_write_json, real_replace = state.write_json, os.replace

    def write_json(path, obj):
        if Path(path).name == state.STATE_JSON:
            saves.append(obj["step"])
            if obj["step"] == 8 and window == "before the commit record":
                raise OSError("killed before train_state.json")
        real_write_json(path, obj)

    def replace(src, dst):
        if saves == [4, 8] and Path(dst).name == state.STATE_TENSORS and window == "after the commit record":
            saves.append("killed")
            raise OSError("killed after train_state.json")
        real_replace(src, dst)

    monkeypatch.setattr(state, "write_json", write_json)
    monkeypatch.setattr(os, "replace", replace)
    with pytest.raises(OSError, match="killed"):
        train(data, run, config, progress=False)
    monkeypatch.undo()
    result = train(data, run, config, progress=False)
    assert result.start_step == (4 if window == "before the commit record" else 8) and result.step == 10
    _same_weights(run, straight_10)


@pytest.fixture
def study(tmp_path) -> Path:
    """A paper-protocol study: P01 answered everything (8 trials, 3 ratings), P02 its first 2 trials."""
    from studies.entry import enter
    from studies.protocol import load_protocol
    from studies.schedule import make_schedule
    from studies.sheets import write_study

    p = load_protocol("paper")
    root = write_study(tmp_path / "study", p, make_schedule(p, 4, seed=0))
    answers = iter(["1"] * 8 + ["4"] * 3)
    assert enter(root, "P01", ask=lambda _: next(answers), say=lambda _: None) == 11
    answers = iter(["1", "2", "q"])
    assert enter(root, "P02", ask=lambda _: next(answers), say=lambda _: None) == 2
    return root


CUT_ROW = "P02,mood,3,ha"  # an answer being appended when the machine died


@pytest.mark.parametrize("name,how", [
    ("responses.csv", "cut"), ("questionnaire.csv", "cut"), ("schedule.csv", "truncate"),
    ("participants.csv", "garbage"), ("schedule.json", "truncate"), ("protocol.toml", "garbage"),
])
def test_damaged_study_file_is_refused_naming_it_and_nothing_is_overwritten(study, capsys, name, how):
    """Loading, answer entry and `autoop study analyze` refuse a damaged sheet naming the file (and the line
    where there is one); no byte of the study changes."""
    from autoop.cli.main import main
    from studies.entry import enter
    from studies.errors import StudyError
    from studies.sheets import load_study

    path = study / name
    if how == "cut":
        path.write_bytes(path.read_bytes() + CUT_ROW.encode())
    else:
        _damage(path, how)
    before = _snapshot(study)
    with pytest.raises(StudyError) as e:
        load_study(study)
    assert e.value.path == str(path)
    if how == "cut":
        assert e.value.line == len(path.read_text().splitlines()) and "truncated or corrupt row" in str(e.value)
    with pytest.raises(StudyError) as e:
        enter(study, "P02", ask=lambda _: "1", say=lambda _: None)
    assert e.value.path == str(path)
    assert main(["study", "analyze", str(study)]) == 2
    assert str(path) in capsys.readouterr().err
    assert _snapshot(study) == before


def test_study_entry_cut_mid_answer_resumes_once_the_cut_line_is_removed(study):
    """A crash while an answer was being appended leaves a cut last line, which is refused (above); with that
    line deleted (the answer that was being typed), entry resumes at the first trial without an answer and
    every earlier answer is still there, unchanged."""
    from studies.entry import enter
    from studies.sheets import RESPONSES, load_study

    path = study / RESPONSES
    recorded = path.read_bytes()
    path.write_bytes(recorded + CUT_ROW.encode())
    path.write_bytes(path.read_bytes()[: -len(CUT_ROW)])  # what the refusal asks for: drop the cut line
    prompts = []
    answers = iter(["1"] * 6 + ["3"] * 3)
    assert enter(study, "P02", ask=lambda _: next(answers), say=prompts.append) == 9
    assert prompts[0] == "P02: 6 trial(s) to answer (q to stop)"
    assert path.read_bytes().startswith(recorded)
    s = load_study(study)
    assert not s.pending("P02") and len([r for r in s.responses if r.participant == "P02"]) == 8
