"""The G1 model, loaded from the installed example-robot-data package (no copy in this repository).

The URDF is found through the package's install prefix, its ``package://`` mesh paths are resolved to
that prefix, and MjSpec turns it into a MuJoCo model; we add the free joint on the pelvis, one position
(PD) actuator per joint with the URDF's effort limit as its torque limit, and keep only the feet's contact
points (the URDF's four spheres under each foot) colliding with the floor.
"""

from __future__ import annotations

import importlib.metadata
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import mujoco

from embodiments.scene import look_at_xyaxes

URDF_RELATIVE = "robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"
FOOT_BODIES = ("left_ankle_roll_link", "right_ankle_roll_link")

LEG_JOINTS = (
    "left_hip_pitch_joint", "left_hip_roll_joint", "left_hip_yaw_joint", "left_knee_joint",
    "left_ankle_pitch_joint", "left_ankle_roll_joint",
    "right_hip_pitch_joint", "right_hip_roll_joint", "right_hip_yaw_joint", "right_knee_joint",
    "right_ankle_pitch_joint", "right_ankle_roll_joint",
)
WAIST_JOINTS = ("waist_yaw_joint", "waist_roll_joint", "waist_pitch_joint")
ARM_JOINTS = tuple(
    f"{side}_{j}_joint" for side in ("left", "right")
    for j in ("shoulder_pitch", "shoulder_roll", "shoulder_yaw", "elbow", "wrist_roll", "wrist_pitch", "wrist_yaw")
)
ALL_JOINTS = LEG_JOINTS + WAIST_JOINTS + ARM_JOINTS


class G1AssetsMissing(FileNotFoundError):
    """example-robot-data is not installed, or has no G1."""


def data_root() -> Path:
    """``share/example-robot-data`` under the installed package's prefix."""
    try:
        dist = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        raise G1AssetsMissing("the example-robot-data package is not installed (pip install example-robot-data)") from None
    root = Path(str(dist.locate_file("cmeel.prefix/share/example-robot-data")))
    if not (root / URDF_RELATIVE).is_file():
        raise G1AssetsMissing(f"example-robot-data {dist.version} has no {URDF_RELATIVE} under {root}")
    return root


@lru_cache(maxsize=1)
def effort_limits() -> dict[str, float]:
    """Joint name -> effort limit (Nm) from the URDF."""
    tree = ET.parse(data_root() / URDF_RELATIVE)
    out = {}
    for j in tree.getroot().iter("joint"):
        lim = j.find("limit")
        if lim is not None and j.get("type") == "revolute":
            out[j.get("name")] = float(lim.get("effort"))
    return out


@dataclass(frozen=True)
class G1Gains:
    """PD gains (Nm/rad, Nm s/rad). Legs: the policy's gains, set from its facts file by the controller."""

    leg_kp: tuple[float, ...] = (100, 100, 100, 150, 40, 40) * 2
    leg_kd: tuple[float, ...] = (2, 2, 2, 4, 2, 2) * 2
    waist_kp: float = 600.0  # the upper body weighs ~15 kg: 200 Nm/rad sagged 0.06 rad in pitch
    waist_kd: float = 10.0
    arm_kp: float = 40.0
    arm_kd: float = 1.0
    armature: float = 0.01
    extra: dict[str, float] = field(default_factory=dict)


def build_g1(gains: G1Gains = G1Gains()) -> mujoco.MjSpec:
    """The G1 spec: free-joint pelvis, 29 position actuators, feet contact points only."""
    root = data_root()
    text = (root / URDF_RELATIVE).read_text(encoding="utf-8")
    text = text.replace("package://example-robot-data/", f"{root.as_posix()}/")
    text = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler discardvisual="false" fusestatic="false" '
                  r'balanceinertia="true" strippath="false"/></mujoco>', text, count=1)
    spec = mujoco.MjSpec.from_string(text)
    spec.modelname = "g1"
    spec.compiler.degree = False
    pelvis = spec.body("pelvis")
    pelvis.pos = [0, 0, 0.793]
    pelvis.add_freejoint(name="root")
    feet = {spec.body(b).name for b in FOOT_BODIES}
    for g in spec.geoms:
        body = g.parent.name if hasattr(g, "parent") else ""
        if g.type == mujoco.mjtGeom.mjGEOM_SPHERE and body in feet:
            g.contype, g.conaffinity, g.condim = 1, 1, 3
            g.friction = [1.0, 0.005, 0.0001]
        else:
            g.contype, g.conaffinity = 0, 0
    limits = effort_limits()
    kp = dict(zip(LEG_JOINTS, gains.leg_kp))
    kd = dict(zip(LEG_JOINTS, gains.leg_kd))
    for j in WAIST_JOINTS:
        kp[j], kd[j] = gains.waist_kp, gains.waist_kd
    for j in ARM_JOINTS:
        kp[j], kd[j] = gains.arm_kp, gains.arm_kd
    for j in spec.joints:
        if j.name in kp:
            j.armature = gains.armature
    for name in ALL_JOINTS:
        act = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.gainprm[0] = kp[name]
        act.biasprm[1] = -kp[name]
        act.biasprm[2] = -kd[name]
        act.forcelimited = True
        act.forcerange = [-limits[name], limits[name]]
    spec.body("pelvis").add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=[-2.4, -3.0, 1.2],
                                   xyaxes=look_at_xyaxes([-2.4, -3.0, 1.2], [0.8, 0.0, -0.3]), fovy=55)
    return spec

