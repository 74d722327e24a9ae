"""The push probe of ``autoop embodiment check`` and the push hook under it (short runs only)."""

from __future__ import annotations

import json

import mujoco
import numpy as np
import pytest

import embodiments
from autoop.cli.embodiment_cmd import print_push
from autoop.cli.main import main
from embodiments.check import PUSH_DIRECTIONS, push_trial, run_check
from interface import ValidationError
from interface.timing import DT

SECTION_KEYS = {"directions_deg", "force_n", "fraction_of_weight", "impulse_ns", "saturated", "min_fraction",
                "min_direction_deg", "fell_unpushed", "mode", "command"}


def make(name: str, **kw):
    try:
        return embodiments.make(name, **kw)
    except embodiments.EmbodimentUnavailable as e:
        pytest.skip(f"{name}: {e}")


def check_shape(push: dict, directions: tuple[float, ...], weight: float, steps: int, max_fraction: float) -> None:
    assert set(push) == {"duration_s", "body_weight_n", "max_fraction", "bisection_steps", "seed", "sim_seconds",
                         "trials", "standing", "walking"}
    assert push["duration_s"] == pytest.approx(0.2) and push["body_weight_n"] == pytest.approx(weight)
    assert push["bisection_steps"] == steps and push["max_fraction"] == max_fraction
    resolution = max_fraction / 2 ** steps
    for name, mode in (("standing", "stand"), ("walking", "walk")):
        s = push[name]
        assert set(s) == SECTION_KEYS and s["mode"] == mode
        assert s["directions_deg"] == list(directions)
        f = np.array(s["fraction_of_weight"])
        assert len(f) == len(s["force_n"]) == len(s["impulse_ns"]) == len(directions)
        assert ((f >= 0) & (f < max_fraction)).all()
        np.testing.assert_allclose(f / resolution, np.round(f / resolution), atol=1e-9)  # bisection points
        np.testing.assert_allclose(s["force_n"], f * weight)
        np.testing.assert_allclose(s["impulse_ns"], f * weight * 0.2)
        top = max_fraction - resolution  # every trial survived
        assert s["saturated"] == [bool(abs(x - top) < 1e-12) for x in f]
        assert s["min_fraction"] == f.min() and s["min_direction_deg"] == directions[int(np.argmin(f))]
    assert push["walking"]["command"] == {"walk.vx": 0.5} and push["standing"]["command"] == {}
    json.dumps(push)  # JSON-ready


@pytest.mark.parametrize("name", embodiments.names())
def test_push_probe_shape_on_every_robot(name):
    """run_check's push section, on every registered robot (2 directions, 1 bisection step)."""
    robot = make(name)
    try:
        report = run_check(robot, only=["push"], push_options={"directions": (0.0, 180.0), "steps": 1})
    finally:
        robot.close()
    assert report["probes"] == []
    check_shape(report["push"], (0.0, 180.0), robot.mass * 9.81, 1, 1.0)
    # baseline (2) + one trial per direction and condition
    assert report["push"]["trials"] == 2 + 2 * 2 * (0 if report["push"]["standing"]["fell_unpushed"] else 1)


def test_cli_push_probe_json_and_table(capsys):
    code = main(["embodiment", "check", "bdx", "--json", "--probe", "push", "--push-steps", "1", "--push-max", "0.5"])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    push = report["push"]
    check_shape(push, PUSH_DIRECTIONS, embodiments.make("bdx").mass * 9.81, 1, 0.5)
    assert not push["standing"]["fell_unpushed"] and not push["walking"]["fell_unpushed"]
    print_push(push)
    out = capsys.readouterr().out
    assert "largest 0.20 s horizontal push survived" in out and "standing x weight" in out
    lines = out.strip().splitlines()
    assert "315 deg" in out and any(line.startswith("min ") for line in lines)
    assert (">= " in out) == any(push["standing"]["saturated"] + push["walking"]["saturated"])


def test_skip_leaves_a_probe_out_and_refuses_unknown_names(capsys):
    robot = embodiments.make("bdx")
    report = run_check(robot, only=["stand", "push"], skip=["push"])
    assert [p["name"] for p in report["probes"]] == ["stand"] and "push" not in report
    assert main(["embodiment", "check", "bdx", "--skip", "moonwalk"]) == 2
    assert "unknown probe 'moonwalk'" in capsys.readouterr().err
    assert main(["embodiment", "check", "bdx", "--push-steps", "0"]) == 2  # refused before any probe runs
    assert "--push-steps: expected an integer in [1, 30], got 0" in capsys.readouterr().err


def _record_root_force(monkeypatch, robot) -> list[np.ndarray]:
    """The root's applied wrench at every physics substep (recorded just before mj_step)."""
    seen: list[np.ndarray] = []
    real = mujoco.mj_step

    def step(model, data, *a):
        seen.append(data.xfrc_applied[robot._root].copy())
        real(model, data, *a)

    monkeypatch.setattr(mujoco, "mj_step", step)
    return seen


def test_push_is_applied_for_exactly_the_substeps_of_its_duration(monkeypatch):
    """0.2 s at 500 Hz: the force is on for exactly 100 substeps (10 control steps) from the next step, on top
    of a force something else wrote and of the assist's torque, which are left as they were."""
    robot = embodiments.make("bdx", assist=True)
    robot.reset(0)
    seen = _record_root_force(monkeypatch, robot)
    other = np.array([1.0, -2.0, 0.5])
    robot.data.xfrc_applied[robot._root, :3] = other  # e.g. a test subclass's own force
    robot.step()
    force = np.array([30.0, -10.0, 0.0])
    assert robot.push(force, 0.2) == pytest.approx(0.2)
    for _ in range(12):
        robot.step()
    f = np.array(seen)[:, :3] - other
    assert len(f) == 13 * robot.substeps == 130
    on = np.linalg.norm(f, axis=1) > 1e-9
    assert on.sum() == 100 and on[10:110].all()  # contiguous, starting at the first substep after push()
    np.testing.assert_allclose(f[on], np.tile(force, (100, 1)))
    np.testing.assert_allclose(robot.data.xfrc_applied[robot._root, :3], other)  # restored
    assert np.abs(np.array(seen)[:, 3:]).max() > 0  # the assist torque is still written
    # whole substeps; reset ends a push still going on; bad pushes are refused
    assert robot.push(force, 0.0051) == pytest.approx(0.006)
    robot.reset(0)
    seen.clear()
    robot.step()
    assert np.abs(np.array(seen)[:, :3]).max() == 0
    with pytest.raises(ValidationError, match="force"):
        robot.push(np.zeros(2), 0.2)
    with pytest.raises(ValidationError, match="seconds"):
        robot.push(force, -0.1)


def test_push_changes_the_horizontal_momentum_by_force_times_duration():
    """The robot in the air (no contact): its horizontal momentum changes by exactly force x 0.2 s."""
    robot = embodiments.make("bdx")
    robot.reset(0)
    m, d = robot.model, robot.data
    d.qpos[robot._root_qadr + 2] += 1.5
    mujoco.mj_forward(m, d)

    def momentum() -> np.ndarray:
        mujoco.mj_forward(m, d)
        mujoco.mj_subtreeVel(m, d)
        return robot.mass * d.subtree_linvel[robot._root][:2].copy()

    p0 = momentum()
    force = np.array([40.0, -25.0, 0.0])
    robot.push(force, 0.2)
    for _ in range(int(round(0.2 / DT))):
        robot.step()
    assert d.ncon == 0
    np.testing.assert_allclose(momentum() - p0, force[:2] * 0.2, atol=0.02)


def test_a_huge_push_fells_bdx_and_none_does_not():
    robot = embodiments.make("bdx")
    weight = robot.body_weight
    assert weight == pytest.approx(robot.mass * 9.81)
    assert push_trial(robot, "standing", 0.0, 0.0).survived
    fell = push_trial(robot, "standing", 2.0 * weight, 0.0)
    assert not fell.survived and fell.sim_seconds < 4.2 and fell.push_seconds == pytest.approx(0.2)
