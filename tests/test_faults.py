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
from model_factories import make_model, one_thread  # noqa: F401  (fixture)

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


def _pose(x, y, z, yaw):
    return np.concatenate([[x, y, z], quat_from_yaw(yaw)])


class _Inputs:
    """A spy on ``model.predict``: records the human rows ``(M, 8)`` of every plan, then runs the real one."""

    def __init__(self, model):
        self.human: list[np.ndarray] = []
        predict = model.predict

        def spy(human, past, mood, **kw):
            self.human.append(human[0].numpy().copy())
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


def test_runtime_holds_the_last_pose_untracked_through_missing_and_nan_frames_and_resumes():
    """50 lost frames (None, NaN, inf, wrong shape, non-unit quaternion, junk) between two tracked people:
    every tick still gives a valid command; the model sees the last tracked pose flagged untracked (what the
    recordings hold there), and the new pose, tracked, as soon as tracking returns."""
    model = make_model(seed=1)
    seen = _Inputs(model)
    cfg = RuntimeConfig(replan_every=5, seed=2)
    rt = StreamingPredictor(model, "default", cfg)
    twin = StreamingPredictor(make_model(seed=1), "default", cfg)  # tracking never comes back for this one
    robot = _pose(0.0, 0.0, 0.38, 0.2)
    a, b = _pose(2.0, 0.5, 1.7, np.pi), _pose(-1.0, 1.5, 1.6, 0.0)
    half_nan = a.copy()
    half_nan[4] = np.nan
    lost = [None, np.full(7, np.nan), half_nan, np.full(7, np.inf), np.zeros(5), a * 3.0, "junk"]
    frames, twin_frames = [], []
    for j in range(120):
        if j < 30:
            human = twin_human = a
        elif j < 80:
            human = twin_human = lost[j % len(lost)]
        else:
            human, twin_human = b, None
        frames.append(rt.step(j * DT, robot, human))
        twin_frames.append(twin.step(j * DT, robot, twin_human))
    assert all(_valid(f) for f in frames + twin_frames)
    s = rt.stats
    assert s.untracked == 50 and s.bad_human == sum(1 for j in range(30, 80) if lost[j % len(lost)] is not None)
    held, back = human_rows(a, robot, False), human_rows(b, robot, True)
    for i, rows in enumerate(seen.human):  # plan i is made at tick 5 i from ticks 5 i - 15 .. 5 i - 1
        for r, tick in zip(rows, range(5 * i - 15, 5 * i)):
            if 30 <= tick < 80:
                assert np.allclose(r, held, atol=1e-6), (i, tick)  # the last tracked pose, tracked = 0
            elif tick >= 80:
                assert np.allclose(r, back, atol=1e-6), (i, tick)  # resumed: the new pose, tracked = 1
    assert seen.human[-1][-1][7] == 1.0 and len(seen.human) == 24
    # the same stream as the twin until the first plan that sees the person again, then its own
    axes, twin_axes = np.stack([f.axes for f in frames]), np.stack([f.axes for f in twin_frames])
    assert np.array_equal(axes[:85], twin_axes[:85]) and not np.allclose(axes[85:], twin_axes[85:])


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
    """The real closed loop: the person leaves the capture volume for about 3 s and the mocap drops a
    0.5 s burst and single frames (NaN). The robot keeps getting valid commands and stays up; the model sees
    the held pose flagged untracked while the person is away, and their pose relative to the simulated robot
    again once they are back."""
    episode = _leaving_episode(bdx.scene_config.capture_volume)
    away = ~episode.human_tracked
    assert 120 < away.sum() < 180 and not away[:75].any() and not away[-100:].any()
    drop = set(range(20, 45)) | set(range(320, 400, 7))  # while tracked
    model = make_model(seed=0)
    seen = _Inputs(model)
    policy = _MocapDropouts(model, drop, RuntimeConfig(replan_every=5))
    r = rollout(bdx, episode, policy, seed=0)
    assert not r.fell and len(r.axes) == len(episode)
    assert np.isfinite(r.axes).all() and np.all(r.axes >= LOW) and np.all(r.axes <= HIGH)
    stats = policy.stats
    assert stats["bad_human"] == len(drop) and stats["untracked"] == away.sum() + len(drop)
    assert np.array_equal(r.tracked, episode.human_tracked)
    lost = away.copy()
    lost[sorted(drop)] = True
    for i, rows in enumerate(seen.human):
        tick = 5 * i - 1  # the newest frame the plan saw
        if tick < 0:
            continue
        want = human_rows(r.human_poses[tick], r.robot_poses[tick], not lost[tick])
        assert np.allclose(rows[-1], want, atol=1e-4), tick
    last_away = int(np.flatnonzero(away)[-1])
    assert any(rows[-1][7] == 1.0 for i, rows in enumerate(seen.human) if 5 * i - 1 > last_away)


# ------------------------------------------------------------------------------------------ model latency


def _walking(model):
    """Make the mode head choose walk with near certainty (so the stand that follows is a real one)."""
    with torch.no_grad():
        model.network.mode_head.weight.zero_()
        model.network.mode_head.bias.fill_(-10.0)
        model.network.mode_head.bias[MODES.index("walk")] = 10.0
    return model


def test_late_model_in_the_closed_loop_plan_runs_out_then_the_safety_layer_stands_the_robot(bdx):
    """Asynchronous runtime on bdx; after its first plan the model stops answering (a 30 s hang, released at
    the end). The 50 Hz step never waits for it; the current plan runs to its end exactly as planned; then the
    runtime sends nothing and the adapter's safety layer holds for its dead-man timeout, ramps every channel
    to neutral under the slew limits (walking channels first, then the stand) and stands the robot; once the
    model answers again, commands resume."""
    model = _walking(make_model(seed=0))
    predict, release, calls = model.predict, threading.Event(), []

    def late_after_the_first(*a, **k):
        calls.append(time.perf_counter())
        if len(calls) > 1:
            release.wait(timeout=30.0)  # injected latency: 1500 ticks
        return predict(*a, **k)

    model.predict = late_after_the_first
    reference = StreamingPredictor(_walking(make_model(seed=0)), "default", RuntimeConfig(seed=0))  # same plan 1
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
