"""Interactive sessions (issue 19): devices, the gamepad mapping, the 50 Hz session loop and its recording,
shared autonomy, Ctrl-C, and training on what was recorded. Real MuJoCo, scripted input, headless."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from autoop.cli.main import main
from autoop.data.interventions import label_mask
from autoop.data.store import Dataset
from autoop.teleop.bindings import SessionButtons, binding_table, schema_controls
from autoop.teleop.devices import (
    GamepadState,
    RecordingDevice,
    ScriptedDevice,
    ScriptEvent,
    load_script,
    save_script,
)
from autoop.teleop.mapping import GamepadMapper, axes_for
from autoop.teleop.pygame_devices import PLAYSTATION, XBOX, keyboard_state, pad_state
from autoop.train.windows import make_windows
from interface import CHANNEL_NAMES, CHANNELS, MODES, behavior_name, channel_index
from interface.channels import AXES_CONTROLS, BUTTONS
from interface.timing import DT

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "examples" / "teleop-session.json"
CHECKPOINT = ROOT / "autoop" / "checkpoints" / "default"


def _axis(frame_axes, name: str) -> float:
    return float(frame_axes[channel_index(name)])


# ------------------------------------------------------------------------------------------ controls


def test_session_controls_collide_with_nothing_in_the_schema():
    used = schema_controls()
    b = SessionButtons()
    assert {b.deadman, b.takeover, b.hand_back}.isdisjoint(used)
    assert len({b.deadman, b.takeover, b.hand_back}) == 3
    assert {"RB", "LB", "A", "right_trigger", "left_stick_y"} <= used
    for taken in ("RB", "A", "right_trigger"):
        with pytest.raises(Exception, match="bound by the operator-interface schema"):
            SessionButtons(deadman=taken)
    with pytest.raises(Exception, match="must differ"):
        SessionButtons(takeover="back", hand_back="back")


def test_the_docs_bindings_table_is_the_schemas():
    docs = (ROOT / "docs" / "teleop.md").read_text(encoding="utf-8")
    assert "\n".join(binding_table()) in docs


def test_every_binding_maps_its_control_in_its_mode_with_the_modifier_layer():
    for mode in MODES:
        for c in CHANNELS:
            b = c.bindings[mode]
            if b is None:
                continue
            value = 0.6
            pressed = frozenset({b.modifier}) if b.modifier else frozenset()
            axes = axes_for(GamepadState({b.control: value}, pressed), mode)
            want = -value if b.inverted else value
            assert axes[channel_index(c.name)] == pytest.approx(want), (mode, c.name)
            others = [n for n in CHANNEL_NAMES if n != c.name and axes[channel_index(n)] != 0]
            assert not others, (mode, c.name, others)
    # LB re-routes left stick y in walk from walk.vx to head.height; right stick y (no LB layer) stays head.pitch
    held = axes_for(GamepadState({"left_stick_y": 1.0, "right_stick_y": 0.5}, frozenset({"LB"})), "walk")
    assert _axis(held, "walk.vx") == 0 and _axis(held, "head.height") == 1.0 and _axis(held, "head.pitch") == -0.5
    # the trigger has no second layer: gait energy keeps working with LB held
    assert _axis(axes_for(GamepadState({"right_trigger": 0.7}, frozenset({"LB"})), "walk"), "gait.energy") == 0.7


def test_mode_toggles_and_behaviors_fire_on_press_edges_once_with_chords_and_drops():
    m = GamepadMapper("happy")
    assert m.step(0.0, GamepadState()).frame.mode == "stand"
    f = m.step(0.02, GamepadState(pressed=frozenset({"RB"})))
    assert f.toggled and f.frame.mode == "walk"
    assert m.step(0.04, GamepadState(pressed=frozenset({"RB"}))).frame.mode == "walk"  # held: no repeat
    walk_dance = m.step(0.06, GamepadState(pressed=frozenset({"RB", "A"})))  # dance: stand only
    assert walk_dance.frame.behavior is None and walk_dance.dropped == (("dance", "mode"),)
    m.step(0.08, GamepadState())
    assert m.step(0.10, GamepadState(pressed=frozenset({"RB"}))).frame.mode == "stand"
    assert m.step(0.12, GamepadState(pressed=frozenset({"A"}))).frame.behavior == "dance"
    assert m.step(0.14, GamepadState(pressed=frozenset({"A"}))).frame.behavior is None  # one event per press
    m.step(0.16, GamepadState(pressed=frozenset({"LB"})))
    assert m.step(0.18, GamepadState(pressed=frozenset({"LB", "A"}))).frame.behavior == "wiggle"  # the chord
    sad = GamepadMapper("sad", mode="stand")
    assert sad.step(0.0, GamepadState(pressed=frozenset({"A"}))).dropped == (("dance", "mood"),)
    robot = GamepadMapper("happy", playable=("nod",), mode="stand")
    assert robot.step(0.0, GamepadState(pressed=frozenset({"A"}))).dropped == (("dance", "robot"),)


def test_pad_layouts_and_the_keyboard_map_to_the_standard_gamepad():
    # pygame: stick up reads negative, triggers -1 released .. 1 pulled, the d-pad a hat
    s = pad_state(XBOX, [0.0, -1.0, 1.0, 0.03, 0.0, -1.0], [1, 0, 0, 0, 0, 1, 0, 1], [(-1, 0)])
    assert s.axis("left_stick_y") == 1.0 and s.axis("left_trigger") == 1.0 and s.axis("right_trigger") == 0.0
    assert s.axis("right_stick_x") == 0.0  # inside the dead zone
    assert s.pressed == {"A", "RB", "start", "dpad_left"}
    p = pad_state(PLAYSTATION, [0.5, 0.0, 0.0, 0.0, -1.0, 1.0], [0] * 11 + [1], [])
    assert p.axis("left_stick_x") == 0.5 and p.axis("right_trigger") == 1.0 and p.pressed == {"dpad_up"}
    empty = pad_state(XBOX, [], [], [])  # a pad with fewer axes and buttons reads released
    assert all(empty.axis(c) == 0.0 for c in AXES_CONTROLS) and not empty.pressed
    k = keyboard_state(["w", "a", "d", "space", "tab", "left shift", "1", "return"])
    assert k.axis("left_stick_y") == 1.0 and k.axis("left_stick_x") == 0.0 and k.axis("left_trigger") == 1.0
    assert k.pressed == {"RB", "LB", "A", "start"}
    assert SessionButtons().deadman_held(k)


def test_a_script_replays_deterministically_and_a_recording_device_writes_it_back(tmp_path):
    events = load_script(SCRIPT)
    assert events and all(e.kind in ("axis", "press", "release") for e in events)
    a, b = ScriptedDevice(events), RecordingDevice(ScriptedDevice(events))
    states = [a.poll(k * DT) for k in range(700)]
    assert [b.poll(k * DT) for k in range(700)] == states
    save_script(tmp_path / "again.json", b.events())
    c = ScriptedDevice.from_file(tmp_path / "again.json")
    assert [c.poll(k * DT) for k in range(700)] == states
    assert set(AXES_CONTROLS) >= set(states[30].axes) and states[30].axis("left_stick_y") == 1.0
    stop = ScriptedDevice([ScriptEvent(0.0, "press", "A"), ScriptEvent(0.1, "interrupt")])
    assert stop.poll(0.08).held("A")
    with pytest.raises(KeyboardInterrupt):
        stop.poll(0.1)
    (tmp_path / "bad.json").write_text(json.dumps({"events": [{"t": 0, "press": "Z"}]}))
    with pytest.raises(Exception, match="unknown gamepad button"):
        load_script(tmp_path / "bad.json")
    assert "start" in BUTTONS


# ------------------------------------------------------------------------------------ sessions (MuJoCo)


def _replay_mapping(ds: Dataset, script: list[ScriptEvent], episodes: list[int]) -> None:
    """Every frame of the session equals the mapping of the scripted state (dead-man held), or lies in
    the episode's dead-man intervals (released): frame by frame, across the episode cuts."""
    device, mapper, buttons = ScriptedDevice(script), GamepadMapper("happy"), SessionButtons()
    k = 0
    released_before = False
    for i in episodes:
        ep = ds.episode(i)
        dead = np.zeros(len(ep), bool)
        for s, e in ep.meta.extra["deadman"]:
            dead[s:e] = True
        for j in range(len(ep)):
            state = device.poll(k * DT)
            held = buttons.deadman_held(state)
            assert dead[j] == (not held), (i, j)
            prev_mode = MODES[int(ep.commands.mode[j - 1])] if j else mapper.mode
            if held:
                if released_before:
                    mapper.sync(state, prev_mode)
                want = mapper.step(k * DT, state).frame
                got = ep.commands[j]
                assert got.mode == want.mode and got.behavior == want.behavior, (i, j, got, want)
                np.testing.assert_array_equal(ep.commands.axes[j], want.axes.astype(np.float32))
            else:
                mapper.sync(state, MODES[int(ep.commands.mode[j])])
            released_before = not held
            k += 1


@pytest.mark.parametrize("embodiment", ["bdx", "g1"])
def test_a_scripted_gamepad_drives_the_robot_and_the_dataset_reads_back_those_commands(embodiment, tmp_path, capsys):
    out = tmp_path / "teleop"
    seconds = "14"
    code = main(["teleop", "--embodiment", embodiment, "--out", str(out), "--device", "scripted", "--script",
                 str(SCRIPT), "--mood", "happy", "--operator", "op1", "--participant", "p07", "--seconds", seconds,
                 "--episode-seconds", "5", "--json"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    ds = Dataset.open(out)
    n = round(float(seconds) / DT)
    assert report["frames"] == n == ds.total_frames
    assert [e.length for e in ds.episodes] == [250, 250, n - 500]
    metas = [e.meta for e in ds.episodes]
    assert {(m.operator, m.participant, m.mood, m.embodiment, m.source) for m in metas} == {
        ("op1", "p07", "happy", embodiment, "teleop")}
    assert [m.extra["teleop"]["start_frame"] for m in metas] == [0, 250, 500]
    _replay_mapping(ds, load_script(SCRIPT), [0, 1, 2])

    eps = [ds.episode(i) for i in range(3)]
    cmd = np.concatenate([e.commands.axes for e in eps])
    mode = np.concatenate([e.commands.mode for e in eps])
    beh = np.concatenate([e.commands.behavior for e in eps])
    robot = np.concatenate([e.robot_pose for e in eps])
    walk = MODES.index("walk")
    # walk: stick forward -> walk.vx = 1 in walk mode, and the robot moved forward
    assert (cmd[25:100, channel_index("walk.vx")] == 1.0).all() and (mode[25:100] == walk).all()
    assert robot[185, 0] - robot[20, 0] > 0.15  # started facing +x (g1's walker takes ~1.5 s to step off)
    # turn: right stick left -> yaw rate +0.8 (inverted binding)
    assert (cmd[100:150, channel_index("walk.yaw_rate")] == pytest.approx(0.8))
    # stand (RB at 3.6 s), then the head: right stick in stand drives head.yaw / head.pitch
    assert (mode[185:490] != walk).all()
    assert cmd[210, channel_index("head.yaw")] == pytest.approx(-0.7)
    assert cmd[240, channel_index("head.pitch")] == pytest.approx(-0.5)
    # the two behaviors, each once, on the frame its button was pressed
    events = {behavior_name(int(b)): int(i) for i, b in enumerate(beh) if b}
    assert events == {"nod": 160, "dance": 280}
    # dead-man released at 11 s while walking: frames 550..624 are the safety layer's, ending in a stand
    last = ds.episode(2)
    assert last.meta.extra["deadman"] == [[50, 125]]
    stood = last.commands.axes[110:125]
    assert (last.commands.mode[110:125] != walk).all() and not stood[:, :3].any()
    assert last.commands.axes[49, channel_index("walk.vx")] == pytest.approx(0.6)
    # held again at 12.5 s: resumed in the stand the safety layer left, the head yaw from the stick
    assert last.commands.mode[135] != walk and last.commands.axes[135, channel_index("head.yaw")] == 0.5
    assert main(["data", "info", str(out), "--check"]) == 0
    # the dead-man frames are no training labels
    labels = label_mask(last.meta.extra, len(last))
    assert labels is not None and not labels[50:125].any() and labels[:50].all()


def _takeover_script(tmp_path: Path) -> Path:
    events = [{"t": 0.0, "axis": "left_trigger", "value": 1.0},
              {"t": 2.0, "press": "start"}, {"t": 2.1, "release": "start"},
              {"t": 2.2, "press": "RB"}, {"t": 2.3, "release": "RB"}, {"t": 2.2, "axis": "left_stick_y", "value": 0.5},
              {"t": 4.0, "press": "back"}, {"t": 4.1, "release": "back"}, {"t": 4.0, "axis": "left_stick_y", "value": 0}]
    path = tmp_path / "takeover.json"
    path.write_text(json.dumps({"events": events}))
    return path


@pytest.fixture(scope="module")
def takeover_data(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("takeover")
    out = tmp / "shared"
    code = main(["teleop", "--out", str(out), "--device", "scripted", "--script", str(_takeover_script(tmp)),
                 "--checkpoint", str(CHECKPOINT), "--mood", "default", "--seconds", "6", "--episode-seconds", "6",
                 "--threads", "1", "--seed", "3"])
    assert code == 0
    return out


def test_a_takeover_and_hand_back_are_recorded_and_marked(takeover_data):
    ds = Dataset.open(takeover_data)
    assert len(ds.episodes) == 1
    ep = ds.episode(0)
    extra = ep.meta.extra
    # start pressed at 2.0 s: the operator drives frames 100..199, back at 4.0 s hands it to the model
    assert extra["interventions"] == [[100, 200]] and extra["deadman"] == []
    assert extra["teleop"]["checkpoint"] == str(CHECKPOINT)
    # the operator's frames are the mapping's, from the mode the model left (RB at 2.2 s toggles it)
    device, mapper = ScriptedDevice(load_script(takeover_data.parent / "takeover.json")), GamepadMapper("default")
    for k in range(200):
        state = device.poll(k * DT)
        if k == 100:
            mapper.sync(state, MODES[int(ep.commands.mode[99])])
        if k >= 100:
            want = mapper.step(k * DT, state).frame
            assert ep.commands[k].mode == want.mode and ep.commands[k].behavior == want.behavior, k
            np.testing.assert_array_equal(ep.commands.axes[k], want.axes.astype(np.float32))
    assert ep.commands.mode[115] != ep.commands.mode[99]  # the toggle
    # the model drove before and after; it does not hold the operator's stick
    assert not (ep.commands.axes[:100, channel_index("walk.vx")] == 0.5).all()
    labels = label_mask(extra, len(ep))
    assert labels.sum() == 100 and labels[100:200].all()
    w = make_windows([ep], 15, 25)
    assert len(w) == 200 - 100 - 25 + 1 and w.start.min() == 100 and w.start.max() == 175
    assert main(["data", "info", str(takeover_data), "--check"]) == 0


def test_ctrl_c_mid_session_loses_at_most_the_current_frame(tmp_path):
    events = [*load_script(SCRIPT), ScriptEvent(3.1, "interrupt")]
    script = tmp_path / "stop.json"
    save_script(script, events)
    out = tmp_path / "ctrl_c"
    code = main(["teleop", "--out", str(out), "--device", "scripted", "--script", str(script), "--mood", "happy",
                 "--episode-seconds", "2"])
    assert code == 130
    ds = Dataset.open(out)
    # the interrupt came while frame 155 (t = 3.1 s) was polled: frames 0..154 are all there
    assert [e.length for e in ds.episodes] == [100, 55]
    assert ds.episodes[1].meta.extra["teleop"]["interrupted"] is True
    assert ds.episodes[0].meta.extra["teleop"]["interrupted"] is False
    np.testing.assert_allclose(ds.episode(1).commands.t[-1], 154 * DT)
    # rerunning the same command appends a second session
    assert main(["teleop", "--out", str(out), "--device", "scripted", "--script", str(script), "--mood", "happy",
                 "--episode-seconds", "2"]) == 130
    ds = Dataset.open(out)
    assert [e.meta.extra["teleop"]["session"] for e in ds.episodes] == [1, 1, 2, 2]


def test_a_crash_mid_session_writes_the_frames_so_far(tmp_path):
    from autoop.hri.human import sample_participants
    from autoop.teleop import SessionConfig, SimulatedPerson, run_session
    from embodiments.scene import CaptureVolume

    def boom(tick):
        if tick.frame == 77:
            raise RuntimeError("viewer crashed")

    person = SimulatedPerson(sample_participants(1, 0)[0], CaptureVolume((0.0, 0.0), (6.0, 6.0)), 0)
    with pytest.raises(RuntimeError, match="viewer crashed"):
        run_session(tmp_path / "crash", SessionConfig(mood="happy", episode_seconds=1.0), ScriptedDevice(load_script(SCRIPT)),
                    person, observers=[boom])
    ds = Dataset.open(tmp_path / "crash")
    assert [e.length for e in ds.episodes] == [50, 28]  # frame 77 was recorded before its observer ran


def test_the_person_can_be_replayed_or_walked_by_a_second_device(tmp_path):
    first = tmp_path / "first"
    assert main(["teleop", "--out", str(first), "--device", "scripted", "--script", str(SCRIPT), "--seconds", "3",
                 "--mood", "happy", "--seed", "5"]) == 0
    source = Dataset.open(first).episode(0)
    again = tmp_path / "again"
    assert main(["teleop", "--out", str(again), "--device", "scripted", "--script", str(SCRIPT), "--seconds", "3",
                 "--mood", "happy", "--human", "replay", "--replay", str(first), "--replay-episode", "0"]) == 0
    ep = Dataset.open(again).episode(0)
    np.testing.assert_array_equal(ep.human_pose, source.human_pose)
    np.testing.assert_allclose(ep.robot_pose[0, :2], source.robot_pose[0, :2], atol=1e-3)
    assert ep.meta.participant == source.meta.participant and ep.meta.extra["teleop"]["human"] == "replay:first:0"
    walker = tmp_path / "walker.json"
    walker.write_text(json.dumps({"events": [{"t": 0.0, "axis": "left_stick_y", "value": 1.0}]}))
    live = tmp_path / "live"
    assert main(["teleop", "--out", str(live), "--device", "scripted", "--script", str(SCRIPT), "--seconds", "2",
                 "--human", "device", "--human-script", str(walker), "--participant", "p02"]) == 0
    ep = Dataset.open(live).episode(0)
    # starts 2 m ahead facing the robot (-x) and walks 1.2 m/s toward it
    assert ep.human_pose[0, 0] == pytest.approx(2.0) and ep.human_pose[-1, 0] == pytest.approx(2.0 - 1.2 * 1.98, abs=0.03)


def test_option_rules_give_one_clear_error(tmp_path, capsys):
    assert main(["teleop", "--out", str(tmp_path / "x"), "--device", "scripted"]) == 2
    assert "needs a script" in capsys.readouterr().err
    assert main(["teleop", "--out", str(tmp_path / "x"), "--device", "gamepad", "--seconds", "1"]) == 2
    assert "pygame" in capsys.readouterr().err  # not installed, or no joystick connected
    assert main(["teleop", "--out", str(tmp_path / "x"), "--device", "scripted", "--script", str(SCRIPT),
                 "--human", "replay"]) == 2
    assert "--replay" in capsys.readouterr().err


# -------------------------------------------------------------------------------------------- training


def test_train_runs_on_a_teleoperated_dataset_and_on_one_with_interventions(tmp_path, takeover_data):
    plain = tmp_path / "plain"
    assert main(["teleop", "--out", str(plain), "--device", "scripted", "--script", str(SCRIPT), "--mood", "happy",
                 "--seconds", "6"]) == 0
    for data in (plain, takeover_data):
        run = tmp_path / f"run_{data.name}"
        assert main(["train", "--data", str(data), "--out", str(run), "--config", "tiny", "--steps", "3",
                     "--threads", "1", "--quiet", "--json"]) == 0
        assert (run / "config.json").exists()


def test_teleop_shows_its_session_in_the_browser_view(tmp_path, monkeypatch, capsys):
    """``--viewer browser``: the real browser view (its own process) draws a teleop session with a takeover;
    ``auto`` means that view for a person at a device and none for a script."""
    from autoop.cli.teleop_cmd import viewer_kind
    from autoop.teleop import viewers

    opened = []
    real = viewers.open_viewer

    def keep(kind, **kw):
        view = real(kind, **kw)
        opened.append((kind, view))
        return view

    monkeypatch.setattr(viewers, "open_viewer", keep)
    out = tmp_path / "viewed"
    code = main(["teleop", "--out", str(out), "--device", "scripted", "--script", str(_takeover_script(tmp_path)),
                 "--checkpoint", str(CHECKPOINT), "--seconds", "5", "--viewer", "browser", "--port", "0",
                 "--threads", "1"])
    assert code == 0
    assert "ssh -L" in capsys.readouterr().out  # the tunnel line is announced
    (kind, view), = opened
    assert kind == "browser" and view.controls is None
    assert 0 < view.frames_drawn <= view.frames_sent and not view._proc.is_alive()
    assert Dataset.open(out).episode(0).meta.extra["interventions"] == [[100, 200]]
    assert [viewer_kind("auto", d) for d in ("gamepad", "keyboard", "scripted")] == ["browser", "browser", "none"]
    assert viewer_kind("mujoco", "scripted") == "mujoco"
