"""The G1 model: Unitree's 29-DoF G1 from example-robot-data, as a :class:`~embodiments.robot_data.UrdfRobot`.

Feet: the URDF's four contact spheres under each ankle-roll link are the only geoms that touch the floor.
Gains: legs get the walking policy's PD gains (the controller sets them from the policy's facts file),
the waist a stiff PD (it carries the whole upper body), the arms a soft one.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from embodiments.robot_data import UrdfRobot, build_urdf_robot
from embodiments.scene import add_track_camera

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


@dataclass(frozen=True)
class G1Gains:
    """PD gains (Nm/rad, Nm s/rad) of the joints the policy does not drive."""

    waist_kp: float = 600.0  # the upper body weighs ~15 kg: 200 Nm/rad sagged 0.06 rad in pitch
    waist_kd: float = 10.0
    arm_kp: float = 40.0
    arm_kd: float = 1.0


def g1_robot(gains: G1Gains = G1Gains()) -> UrdfRobot:
    """The small config that is all G1 needs from example-robot-data."""
    g = dict.fromkeys(WAIST_JOINTS, (gains.waist_kp, gains.waist_kd))
    g.update(dict.fromkeys(ARM_JOINTS, (gains.arm_kp, gains.arm_kd)))
    g.update(dict.fromkeys(LEG_JOINTS, (100.0, 2.0)))  # replaced by the policy's gains at start-up
    return UrdfRobot(urdf="robots/g1_description/urdf/g1_29dof_rev_1_0.urdf", root_body="pelvis", root_height=0.793,
                     foot_bodies=("left_ankle_roll_link", "right_ankle_roll_link"), gains=g)


def build_g1(gains: G1Gains = G1Gains()) -> mujoco.MjSpec:
    """The G1 spec: free-joint pelvis, 29 position actuators, feet contact points only, a stage camera."""
    spec = build_urdf_robot(g1_robot(gains))
    spec.modelname = "g1"
    names = [a.name for a in spec.actuators]
    if tuple(names) != ALL_JOINTS:
        raise ValueError(f"the G1 URDF's joints changed: {names}")
    add_track_camera(spec, "pelvis", 1.32)
    return spec
