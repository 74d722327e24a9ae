"""The small BDX-like biped, built from primitives with MjSpec.

About 0.66 m tall in its walking crouch and 15 kg; legs of 6 DoF (hip yaw, hip roll, hip pitch, knee,
ankle pitch, ankle roll) and a 4 DoF neck (neck pitch, head pitch, head yaw, head roll).

**Deviation from BDX**: BDX has 5-DoF legs (no ankle roll). A feasibility study (shared notes,
biped-walking.md) found that a model-based walker on such legs cannot step sideways or keep lateral
balance through mixed command changes, because a flat foot pins the hip-roll axis. We add an ankle roll
joint, which the study named as the lead; see docs/bdx.md.

Frames: the root body ``torso`` has its origin at the pelvis centre, between the hip joints, x forward,
y left, z up. Hip yaw joints sit at (0, +-HIP_Y, 0); hip roll and pitch intersect HIP_DROP below them on
the yaw axis; thigh and shank are THIGH and SHANK long; ankle pitch and roll intersect ANKLE_HEIGHT above
the sole. Joint angles are 0 with the legs straight down and the foot flat.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from embodiments.robot_data import add_pd_actuator
from embodiments.scene import look_at_xyaxes

HIP_Y = 0.065
HIP_DROP = 0.04
THIGH = 0.16
SHANK = 0.16
ANKLE_HEIGHT = 0.04
FOOT_SIZE = (0.20, 0.10, 0.02)  # full lengths x, y, z
FOOT_X_OFFSET = 0.01  # foot centre ahead of the ankle
NECK_LENGTH = 0.12
NECK_BASE = (0.045, 0.0, 0.115)  # neck pitch joint in the torso frame

LEG_JOINTS = ("hip_yaw", "hip_roll", "hip_pitch", "knee", "ankle_pitch", "ankle_roll")
NECK_JOINTS = ("neck_pitch", "head_pitch", "head_yaw", "head_roll")
SIDES = ("left", "right")


@dataclass(frozen=True)
class BipedGains:
    """Position-actuator gains and torque limits (Nm/rad, Nm s/rad, Nm)."""

    leg_kp: float = 800.0
    leg_kd: float = 16.0
    hip_knee_torque: float = 40.0
    ankle_torque: float = 25.0
    neck_kp: float = 60.0
    neck_kd: float = 1.5
    neck_torque: float = 10.0
    armature: float = 0.02
    damping: float = 0.2


#: Joint ranges, rad.
JOINT_RANGES: dict[str, tuple[float, float]] = {
    "hip_yaw": (-0.6, 0.6),
    "hip_roll": (-0.5, 0.5),
    "hip_pitch": (-1.6, 0.8),
    "knee": (0.0, 2.2),
    "ankle_pitch": (-1.0, 1.0),
    "ankle_roll": (-0.5, 0.5),
    "neck_pitch": (-0.4, 1.2),
    "head_pitch": (-1.0, 1.0),
    "head_yaw": (-1.3, 1.3),
    "head_roll": (-0.6, 0.6),
}


def joint_range(joint: str) -> tuple[float, float]:
    """Range (rad) of an actuated joint by its full name (``left_knee``, ``head_yaw``...)."""
    return JOINT_RANGES[joint.split("_", 1)[1] if joint.startswith(SIDES) else joint]


def joint_names() -> tuple[str, ...]:
    """Actuated joints in actuator order: left leg, right leg, neck."""
    return tuple(f"{s}_{j}" for s in SIDES for j in LEG_JOINTS) + NECK_JOINTS


def build_biped(gains: BipedGains = BipedGains()) -> mujoco.MjSpec:
    """The biped's spec: root body ``torso`` with a free joint, 16 position actuators, feet that collide."""
    spec = mujoco.MjSpec()
    spec.modelname = "bdx"
    spec.compiler.degree = False  # every angle here is in radians
    body_rgba = [0.93, 0.93, 0.9, 1.0]
    dark = [0.18, 0.19, 0.22, 1.0]
    nocol = dict(contype=0, conaffinity=0)

    torso = spec.worldbody.add_body(name="torso", pos=[0, 0, 0.40])
    torso.add_freejoint(name="root")
    torso.add_geom(name="torso_shell", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, pos=[-0.005, 0, 0.065],
                   size=[0.105, 0.095, 0.075], rgba=body_rgba, mass=7.5, **nocol)
    torso.add_geom(name="hip_plate", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0, 0, 0.005], size=[0.05, 0.09, 0.015],
                   rgba=dark, density=0.0, **nocol)
    torso.add_site(name="imu", pos=[0, 0, 0.05])

    neck = torso.add_body(name="neck", pos=list(NECK_BASE))
    _joint(neck, "neck_pitch", [0, 1, 0], gains)
    neck.add_geom(name="neck_geom", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0, 0, 0, NECK_LENGTH],
                  size=[0.022, 0, 0], rgba=dark, mass=0.5, **nocol)
    head = neck.add_body(name="head", pos=[0, 0, NECK_LENGTH])
    _joint(head, "head_pitch", [0, 1, 0], gains)
    _joint(head, "head_yaw", [0, 0, 1], gains)
    _joint(head, "head_roll", [1, 0, 0], gains)
    head.add_geom(name="head_shell", type=mujoco.mjtGeom.mjGEOM_BOX, pos=[0.03, 0, 0.035], size=[0.075, 0.065, 0.04],
                  rgba=body_rgba, mass=1.5, **nocol)
    for side, y in (("l", 0.032), ("r", -0.032)):
        head.add_geom(name=f"eye_{side}", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[0.105, y, 0.04], size=[0.012],
                      rgba=[0.15, 0.6, 1.0, 1.0], density=0.0, **nocol)
        head.add_geom(name=f"antenna_{side}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      fromto=[-0.02, 2 * y, 0.07, -0.05, 2.6 * y, 0.13], size=[0.006, 0, 0], rgba=dark, density=0.0,
                      **nocol)
    head.add_site(name="head_site", pos=[0.03, 0, 0.035])
    head.add_camera(name="head_cam", pos=[0.11, 0, 0.04], xyaxes=[0, -1, 0, 0, 0, 1])

    for side, sign in (("left", 1.0), ("right", -1.0)):
        _leg(torso, side, sign, gains, body_rgba, dark)

    for j in joint_names():
        if j in NECK_JOINTS:
            add_pd_actuator(spec, j, gains.neck_kp, gains.neck_kd, gains.neck_torque, joint_range(j))
        else:
            torque = gains.ankle_torque if "ankle" in j else gains.hip_knee_torque
            add_pd_actuator(spec, j, gains.leg_kp, gains.leg_kd, torque, joint_range(j))
    # a stage view that follows the robot: behind-left of its start heading, looking ahead over it
    torso.add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=[-1.6, -2.0, 1.2],
                     xyaxes=look_at_xyaxes([-1.6, -2.0, 1.2], [0.6, 0.0, 0.35]), fovy=55)
    return spec


def _joint(body: mujoco.MjsBody, name: str, axis: list[float], gains: BipedGains) -> None:
    lo, hi = joint_range(name)
    body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_HINGE, axis=axis, range=[lo, hi], limited=True,
                   armature=gains.armature, damping=gains.damping)


def _leg(torso: mujoco.MjsBody, side: str, sign: float, gains: BipedGains, light: list[float], dark: list[float]) -> None:
    nocol = dict(contype=0, conaffinity=0)
    p = f"{side}_"
    yaw = torso.add_body(name=p + "hip_yaw_link", pos=[0, sign * HIP_Y, 0])
    _joint(yaw, p + "hip_yaw", [0, 0, 1], gains)
    yaw.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[0, 0, -0.015], size=[0.03, 0.015], rgba=dark, mass=0.3,
                 **nocol)
    roll = yaw.add_body(name=p + "hip_roll_link", pos=[0, 0, -HIP_DROP])
    _joint(roll, p + "hip_roll", [1, 0, 0], gains)
    roll.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.03, 0.025, 0.02], rgba=dark, mass=0.3, **nocol)
    thigh = roll.add_body(name=p + "thigh")
    _joint(thigh, p + "hip_pitch", [0, 1, 0], gains)
    thigh.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, -0.01, 0, 0, -THIGH + 0.01], size=[0.032, 0, 0],
                   rgba=light, mass=0.9, **nocol)
    shank = thigh.add_body(name=p + "shank", pos=[0, 0, -THIGH])
    _joint(shank, p + "knee", [0, 1, 0], gains)
    shank.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, -0.01, 0, 0, -SHANK + 0.01], size=[0.026, 0, 0],
                   rgba=light, mass=0.7, **nocol)
    ankle = shank.add_body(name=p + "ankle_link", pos=[0, 0, -SHANK])
    _joint(ankle, p + "ankle_pitch", [0, 1, 0], gains)
    ankle.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02], rgba=dark, mass=0.1, **nocol)
    foot = ankle.add_body(name=p + "foot")
    _joint(foot, p + "ankle_roll", [1, 0, 0], gains)
    foot.add_geom(name=p + "sole", type=mujoco.mjtGeom.mjGEOM_BOX,
                  pos=[FOOT_X_OFFSET, 0, -ANKLE_HEIGHT + 0.5 * FOOT_SIZE[2]],
                  size=[0.5 * FOOT_SIZE[0], 0.5 * FOOT_SIZE[1], 0.5 * FOOT_SIZE[2]], rgba=dark, mass=0.35,
                  contype=1, conaffinity=1, condim=3, friction=[1.0, 0.005, 0.0001])
    foot.add_site(name=p + "sole_site", pos=[FOOT_X_OFFSET, 0, -ANKLE_HEIGHT])


def sole_offset() -> np.ndarray:
    """Sole centre relative to the ankle point, in the foot frame (m)."""
    return np.array([FOOT_X_OFFSET, 0.0, -ANKLE_HEIGHT])
