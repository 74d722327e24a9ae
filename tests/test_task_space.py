"""Task-space behaviors (embodiments/task_space.py): defined once, retargeted by mink onto every robot."""

from __future__ import annotations

import numpy as np
import pytest

import embodiments
from embodiments.retarget import look_error
from embodiments.task_space import TASK_CLIPS, TaskFrame
from interface import behavior
from interface.timing import CONTROL_HZ

NAMES = embodiments.names()


@pytest.fixture(scope="module", params=NAMES)
def robot(request):
    try:
        r = embodiments.make(request.param)
    except embodiments.EmbodimentUnavailable as e:
        pytest.skip(f"{request.param}: {e}")
    yield r
    r.close()


def play(robot, name: str):
    """Play ``name`` in stand mode; per tick while it plays: the IK's own errors, the simulated gaze error
    against the target, and the simulated look direction."""
    robot.reset(0)
    for _ in range(25):
        robot.apply({"axes": {}, "mode": "stand"})
        robot.step()
    c = robot.controller
    body = robot.model.body(c.retarget.gaze_body).id
    start = robot.data.xmat[body].reshape(3, 3)[:, 0].copy()
    assert robot.apply({"axes": {}, "mode": "stand", "behavior": name}).behavior_started == name
    robot.step()
    kinematic, simulated, turned = [], [], []
    for _ in range(int((behavior(name).duration + 0.5) * CONTROL_HZ)):
        robot.apply({"axes": {}, "mode": "stand"})
        obs = robot.step()
        if c.task_frame is None:
            continue
        R = robot.data.xmat[body].reshape(3, 3)
        kinematic.append(c.retarget.errors())
        simulated.append(look_error(R, c.retarget.targets()["gaze"]))
        turned.append(float(np.arccos(np.clip(R[:, 0] @ start, -1, 1))))
    return kinematic, simulated, turned, obs


def test_every_robot_plays_the_task_space_behaviors(robot):
    plays = set(robot.capabilities().behaviors)
    assert set(TASK_CLIPS) <= plays, f"{robot.name} does not play {set(TASK_CLIPS) - plays}"


@pytest.mark.parametrize("name", ["look_away", "cower", "bow", "sigh"])
def test_gaze_and_hand_targets_are_reached(robot, name):
    kinematic, simulated, turned, obs = play(robot, name)
    assert kinematic, f"{name} never played a task-space frame on {robot.name}"
    # the IK reaches what it is asked (within joint limits chosen so that it can on every robot)
    assert max(e["gaze"] for e in kinematic) < 0.01
    for side in robot.controller.retarget.hands:
        assert max(e[side] for e in kinematic) < 0.04, f"{robot.name} {side} hand"
    # the simulated robot follows: within 0.2 rad of the gaze target, 0.1 rad on average
    assert max(simulated) < 0.2 and np.mean(simulated) < 0.1, (max(simulated), np.mean(simulated))
    # and the gaze really turned (look_away: 0.8 rad of yaw at its peak; cower: 0.35 rad of pitch + lean)
    assert max(turned) > 0.3
    assert not obs.fallen


def test_a_frame_scales_with_the_blend_weight():
    f = TASK_CLIPS["cower"](0.5)
    half = f.scaled(0.5)
    assert isinstance(half, TaskFrame)
    assert half.gaze[1] == pytest.approx(0.5 * f.gaze[1]) and half.lean == pytest.approx(0.5 * f.lean)
    assert half.hands["left"][2] == pytest.approx(0.5 * f.hands["left"][2])


def _stepping_run(robot, name: str | None, seconds: float, command: dict | None = None):
    """Stand 0.5 s, then play ``name`` (or send ``command`` for ``seconds``); returns the root's turn (rad,
    unwrapped), its drift (m), the feet's highest lift (m), the modes the robot reported, and the last obs."""
    from embodiments.locomotion.frames import yaw_of_matrix

    robot.reset(0)
    for _ in range(25):
        robot.apply({"axes": {}, "mode": "stand"})
        robot.step()
    root = robot.model.body(robot.root_body).id
    feet = [robot.model.body(b).id for b in robot.foot_bodies]
    z0 = [robot.data.xpos[f][2] for f in feet]
    p0, prev = robot.data.xpos[root][:2].copy(), yaw_of_matrix(robot.data.xmat[root].reshape(3, 3))
    if name is not None:
        assert robot.apply({"axes": {}, "mode": "stand", "behavior": name}).behavior_started == name
    turned, lift, modes = 0.0, 0.0, []
    for _ in range(int(seconds * CONTROL_HZ)):
        robot.apply(command or {"axes": {}, "mode": "stand"})
        obs = robot.step()
        yaw = yaw_of_matrix(robot.data.xmat[root].reshape(3, 3))
        turned += (yaw - prev + np.pi) % (2 * np.pi) - np.pi
        prev = yaw
        lift = max(lift, *(robot.data.xpos[f][2] - z for f, z in zip(feet, z0)))
        modes.append(robot.controller.mode)
    return turned, float(np.linalg.norm(robot.data.xpos[root][:2] - p0)), lift, modes, obs


def test_the_stepping_behaviors_step_on_every_robot(robot):
    """spin and stomp are defined once (a Stepping pattern in task space): each robot's own footstep planner
    turns in place and marks time with high steps, then stands again."""
    caps = robot.capabilities()
    assert {"spin", "stomp"} <= set(caps.behaviors), caps.unsupported_behaviors
    spin = TASK_CLIPS["spin"](0.5).step
    yaw_hi = {c.channel: c.at_high for c in caps.channels}["walk.yaw_rate"]
    turned, drift, _, modes, obs = _stepping_run(robot, "spin", behavior("spin").duration + 1.5)
    assert not obs.fallen
    # it turns left in place: at least 40 % of what the asked rate (clamped to the declared one) would give
    assert turned > 0.4 * min(spin.yaw_rate, yaw_hi) * behavior("spin").duration, turned
    assert drift < 0.15, drift
    assert "walk" in modes and modes[-1] == "stand" and robot.controller.behavior is None
    # stomp lifts the feet higher than the robot's own march in place at the same energy
    _, _, march, _, obs = _stepping_run(robot, None, 2.0, {"axes": {"gait.energy": 1.0}, "mode": "walk"})
    assert not obs.fallen
    _, drift, stomp, modes, obs = _stepping_run(robot, "stomp", behavior("stomp").duration + 3.0)
    assert not obs.fallen and drift < 0.08, drift
    assert stomp > 1.15 * march, (stomp, march)
    assert modes[-1] == "stand"


def test_a_stepping_pattern_is_a_command_not_an_offset():
    f = TASK_CLIPS["stomp"](0.5)
    assert f.step is not None and f.scaled(0.1).step == f.step
    assert TASK_CLIPS["nod"](0.5).step is None
