"""Robots from the installed example-robot-data package, loaded as MuJoCo specs (no copies in this repo).

A robot is one small :class:`UrdfRobot` config: the URDF's path inside the package, the root body, the
bodies whose collision geometry touches the floor, and PD gains per joint. :func:`build_urdf_robot`
finds the package's install prefix, resolves ``package://`` mesh paths, loads the URDF with MjSpec, adds the
free joint, one position (PD) actuator per revolute joint with the URDF's effort limit as its torque limit,
and switches off every collision except the feet's.
"""

from __future__ import annotations

import importlib.metadata
import re
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import mujoco

from embodiments.contract import EmbodimentUnavailable


class RobotDataMissing(EmbodimentUnavailable):
    """example-robot-data is not installed, or lacks the robot asked for."""


@dataclass(frozen=True)
class UrdfRobot:
    """A robot from example-robot-data.

    Attributes:
        urdf: path of the URDF under ``share/example-robot-data``.
        root_body: the floating base; gets the free joint, placed at ``root_height`` (m).
        foot_bodies: bodies whose (URDF) collision geoms collide with the floor; all others do not.
        gains: joint name -> (kp Nm/rad, kd Nm s/rad); joints not named get ``default_gain``.
        armature: reflected rotor inertia added to every actuated joint (kg m^2).
    """

    urdf: str
    root_body: str
    root_height: float
    foot_bodies: tuple[str, ...]
    gains: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    default_gain: tuple[float, float] = (40.0, 1.0)
    armature: float = 0.01


def data_root() -> Path:
    """``share/example-robot-data`` under the installed package's prefix."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise RobotDataMissing("the example-robot-data package is not installed (pip install example-robot-data)") from None
    return Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))


def urdf_path(robot: UrdfRobot | str) -> Path:
    """The installed file of a robot's URDF (a :class:`UrdfRobot`, or its path under the package)."""
    urdf = robot if isinstance(robot, str) else robot.urdf
    path = data_root() / urdf
    if not path.is_file():
        raise RobotDataMissing(f"example-robot-data has no {urdf} (looked in {data_root()})")
    return path


@lru_cache(maxsize=8)
def _joints(path: str) -> tuple[tuple[str, float], ...]:
    tree = ET.parse(path)
    out = []
    for j in tree.getroot().iter("joint"):
        lim = j.find("limit")
        if j.get("type") == "revolute" and lim is not None:
            out.append((j.get("name"), float(lim.get("effort"))))
    return tuple(out)


def effort_limits(robot: UrdfRobot) -> dict[str, float]:
    """Revolute joint name -> effort limit (Nm), in URDF order."""
    return dict(_joints(str(urdf_path(robot))))


def gains_from_effort(urdf: str, saturation: float, damping_ratio: float,
                      soft: Mapping[str, tuple[float, float]] | None = None) -> dict[str, tuple[float, float]]:
    """PD gains from the URDF's effort limits: each joint saturates its torque at ``saturation`` rad of
    error (kp = effort / saturation, Nm/rad) with kd = ``damping_ratio`` x kp (Nm s/rad); joints in ``soft``
    take the gains given there instead (arms that only carry themselves)."""
    out = {name: (effort / saturation, damping_ratio * effort / saturation)
           for name, effort in _joints(str(urdf_path(urdf)))}
    out.update(soft or {})
    return out


def build_urdf_robot(robot: UrdfRobot) -> mujoco.MjSpec:
    """The robot's MjSpec (see the module docstring)."""
    root = data_root()
    text = urdf_path(robot).read_text(encoding="utf-8")
    text = text.replace("package://example-robot-data/", f"{root.as_posix()}/")
    text = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler discardvisual="false" fusestatic="false" '
                  r'balanceinertia="true" strippath="false"/></mujoco>', text, count=1)
    spec = mujoco.MjSpec.from_string(text)
    spec.compiler.degree = False
    base = spec.body(robot.root_body)
    base.pos = [0, 0, robot.root_height]
    base.add_freejoint(name="root")
    feet = set(robot.foot_bodies)
    for g in spec.geoms:
        if g.contype and g.parent.name in feet:
            g.contype, g.conaffinity, g.condim = 1, 1, 3
            g.friction = [1.0, 0.005, 0.0001]
        else:
            g.contype, g.conaffinity = 0, 0
    limits = effort_limits(robot)
    for j in spec.joints:
        if j.name in limits:
            j.armature = robot.armature
    for name, effort in limits.items():
        kp, kd = robot.gains.get(name, robot.default_gain)
        add_pd_actuator(spec, name, kp, kd, effort)
    return spec


def add_pd_actuator(spec: mujoco.MjSpec, joint: str, kp: float, kd: float, torque: float,
                    ctrlrange: tuple[float, float] | None = None) -> mujoco.MjsActuator:
    """A position actuator on ``joint``: torque = kp (target - q) - kd dq, limited to +-``torque`` Nm."""
    act = spec.add_actuator(name=joint, target=joint, trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
    act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
    act.gainprm[0] = kp
    act.biasprm[0] = 0.0
    act.biasprm[1] = -kp
    act.biasprm[2] = -kd
    act.forcelimited = True
    act.forcerange = [-torque, torque]
    if ctrlrange is not None:
        act.ctrllimited = True
        act.ctrlrange = list(ctrlrange)
    return act
