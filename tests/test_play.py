"""``autoop play`` (issue 19, item 3): the participant's session. A scripted device walks the person, the
scripted operator or the shipped model drives the robot, mood / policy / robot switch live at tick
boundaries, recorded episodes carry one mood, one policy and one robot each; the viewers' status."""

from __future__ import annotations

import json
import math
import threading

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.data.store import Dataset
from autoop.errors import AutoOpError
from autoop.eval.rollout import ScriptedPolicy
from autoop.teleop.devices import ScriptedDevice, ScriptEvent
from autoop.teleop.play import (
    DEVICE_BUTTONS,
    PLAY_SOURCE,
    PlayConfig,
    PlayControls,
    PlayError,
    PlayState,
    plan_path,
    run_play,
    standard_persons,
)
from autoop.teleop.viewers import MujocoViewer, StatusBoard, ViewerError

ROBOTS = ("bdx", "g1")


def _walk(*extra: ScriptEvent) -> ScriptedDevice:
    return ScriptedDevice([ScriptEvent(0.0, "axis", "left_stick_y", 0.5), *extra])


class _Switcher:
    """An observer that requests changes at given frames (as a viewer's callbacks would, from the outside)."""

    def __init__(self, controls: PlayControls, at: dict[int, dict]) -> None:
        self.controls, self.at, self.seen = controls, at, []

    def __call__(self, info) -> None:
        self.seen.append((info.frame, info.mood, info.policy, info.robot.name))
        if info.frame in self.at:
            self.controls.request(**self.at[info.frame])


def test_live_switches_apply_at_the_next_tick_and_split_the_recording(tmp_path):
    controls = PlayControls(PlayState("default", "scripted", "bdx"), ("scripted",), ROBOTS)
    sw = _Switcher(controls, {20: {"mood": "happy"}, 40: {"embodiment": "g1"}, 60: {"paused": True}})
    cfg = PlayConfig(embodiment="bdx", policy="scripted", seconds=1.6, realtime=False, episode_seconds=60)
    report = run_play(cfg, _walk(), standard_persons(), {"scripted": ScriptedPolicy()}, controls,
                      out=tmp_path / "ds", observers=[sw])
    moods = {f: m for f, m, _, _ in sw.seen}
    robots = {f: r for f, _, _, r in sw.seen}
    assert moods[20] == "default" and moods[21] == "happy"  # applied at the tick boundary after the request
    assert robots[40] == "bdx" and robots[41] == "g1"
    assert report.frames == 61 and controls.state().paused  # paused after frame 60: nothing more recorded
    ds = Dataset.open(tmp_path / "ds")
    metas = [ds.episode(i).meta for i in range(len(ds.episodes))]
    assert [(m.mood, m.embodiment, len(ds.episode(i))) for i, m in enumerate(metas)] == [
        ("default", "bdx", 21), ("happy", "bdx", 20), ("happy", "g1", 20)]
    assert all(m.source == PLAY_SOURCE and m.operator == "policy:scripted" for m in metas)
    assert metas[0].extra["teleop"]["session"] == 1


def test_device_buttons_cycle_mood_and_the_model_shows_its_plan():
    import torch

    from autoop.teleop.play_setup import model_policy

    torch.set_num_threads(1)
    assert DEVICE_BUTTONS["Y"] == "mood"
    policies = {"model": model_policy("autoop/checkpoints/default", realtime=False, seed=0),
                "scripted": ScriptedPolicy()}
    dev = _walk(ScriptEvent(0.3, "press", "Y"), ScriptEvent(0.4, "release", "Y"),
                ScriptEvent(0.6, "press", "X"), ScriptEvent(0.7, "release", "X"))
    seen = []
    cfg = PlayConfig(embodiment="bdx", policy="model", seconds=1.0, realtime=False)
    run_play(cfg, dev, standard_persons(), policies, observers=[seen.append])
    moods = [i.mood for i in seen]
    assert moods[0] == "default" and "happy" in moods  # Y: the next mood in interface order
    assert seen[0].policy == "model" and seen[-1].policy == "scripted"  # X: the next policy
    plans = [i for i in seen if i.plan_path is not None]
    assert plans and all(i.policy == "model" for i in plans)
    p = plans[0]
    assert p.plan_axes.shape[1] == 10 and p.plan_path.shape == (len(p.plan_axes) + 1, 3)
    assert np.allclose(p.plan_path[0, :2], p.obs.root_pose[:2])


def test_plan_path_integrates_walk_commands_in_the_heading_frame():
    import embodiments

    robot = embodiments.make("bdx")
    try:
        channels = robot.capabilities().channels
    finally:
        robot.close()
    axes = np.zeros((50, 10))
    axes[:, 0] = 1.0  # full forward for 1 s
    facing_y = np.array([1.0, 2.0, 0.3, math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)])
    path = plan_path(axes, "walk", facing_y, channels)
    assert path.shape == (51, 3)
    assert path[-1, 0] == pytest.approx(1.0) and path[-1, 1] == pytest.approx(2.0 + channels[0].high(0.0))
    assert np.allclose(plan_path(axes, "stand", facing_y, channels)[:, :2], [1.0, 2.0])


def test_controls_refuse_unknown_names_and_are_thread_safe():
    c = PlayControls(PlayState("default", "model", "bdx"), ("model", "scripted"), ROBOTS)
    with pytest.raises(PlayError, match="unknown mood"):
        c.request(mood="furious")
    with pytest.raises(PlayError, match="unknown robot"):
        c.request(embodiment="r2d2")
    with pytest.raises(PlayError, match="play control"):
        c.request(speed=3)
    threads = [threading.Thread(target=lambda m=m: [c.request(mood=m) for _ in range(200)])
               for m in ("happy", "sad", "shy")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert c.take()["mood"] in ("happy", "sad", "shy") and c.take() == {}
    assert isinstance(PlayError("x"), AutoOpError)


def test_status_board_says_what_plays_and_the_mujoco_viewer_refuses_without_a_display(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ViewerError, match="needs a display"):
        MujocoViewer()
    infos = []
    cfg = PlayConfig(embodiment="bdx", policy="scripted", seconds=0.2, realtime=False)
    run_play(cfg, _walk(), standard_persons(), {"scripted": ScriptedPolicy()}, observers=[infos.append])
    lines = StatusBoard().update(infos[-1]).lines()
    for key in ("tracked", "mode", "behavior", "dead-man", "takeover", "mood", "policy", "robot", "tick"):
        assert any(line.startswith(f"{key}: ") for line in lines), (key, lines)
    assert "policy: scripted" in lines and "mood: default" in lines and "robot: bdx" in lines


def test_cli_play_records_without_a_viewer_and_bad_set_ups_fail_before_any_server(tmp_path, capsys):
    script = tmp_path / "walk.json"
    script.write_text(json.dumps({"events": [{"t": 0.0, "axis": "left_stick_y", "value": 0.5}]}))
    out = tmp_path / "played"
    assert main(["play", "--embodiment", "bdx", "--person-device", "scripted", "--script", str(script), "--policy",
                 "scripted", "--viewer", "none", "--seconds", "0.4", "--no-realtime", "--out", str(out),
                 "--mood", "sad", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["frames"] == 20 and math.isfinite(report["p99_ms"])
    assert Dataset.open(out).episode(0).meta.mood == "sad"
    # a scripted person without a script, and --port out of range: refused, nothing served
    assert main(["play", "--person-device", "scripted", "--viewer", "browser", "--port", "0"]) == 2
    assert "needs a script" in capsys.readouterr().err
    assert main(["play", "--port", "70000"]) == 2
    assert "--port" in capsys.readouterr().err


def test_the_browser_view_draws_in_its_own_process_off_the_session_cpu_and_its_requests_reach_a_paused_session():
    """The browser view's process (no browser needed): it leaves a pinned session's CPU, a request from the
    page reaches the controls while the loop is paused (no observer calls), the session sends at most ``fps``
    tick messages a second and the process draws them, and close() ends the process."""
    import os
    import time

    from autoop.teleop.browser_view import BrowserView

    controls = PlayControls(PlayState("default", "scripted", "bdx", paused=True), ("scripted",), ROBOTS)
    cores = sorted(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cores[0]})  # as under taskset -c 0: the child inherits the mask
    try:
        view = BrowserView(controls, port=0, fps=10.0)
    finally:
        os.sched_setaffinity(0, set(cores))
    try:
        assert view._proc.is_alive() and view._proc.pid != os.getpid()
        if len(cores) > 1:
            assert cores[0] not in os.sched_getaffinity(view._proc.pid)
        view._back.put(("request", {"paused": False, "mood": "happy"}))  # what the page's controls send
        taken: dict = {}
        deadline = time.monotonic() + 10
        while not taken and time.monotonic() < deadline:
            taken = controls.take()
            time.sleep(0.01)
        assert taken == {"paused": False, "mood": "happy"}
        cfg = PlayConfig(embodiment="bdx", policy="scripted", seconds=1.0, realtime=True)
        report = run_play(cfg, _walk(), standard_persons(), {"scripted": ScriptedPolicy()}, controls,
                          observers=[view])
        assert report.frames == 50
        assert 5 <= view.frames_sent <= 12, view.frames_sent  # 10 a second, not 50
    finally:
        view.close()
    assert not view._proc.is_alive() and view._proc.exitcode == 0
    assert 0 < view.frames_drawn <= view.frames_sent
