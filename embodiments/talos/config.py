"""TALOS for the generic walker: soles, trunk, neck, rest pose, gains from the URDF's effort limits, gait."""

from __future__ import annotations

from embodiments.locomotion.gait import GaitConfig
from embodiments.robot_data import UrdfRobot, gains_from_effort
from embodiments.walker.config import BalanceConfig, GazeJoint, Sole, WalkerConfig

URDF = "robots/talos_data/robots/talos_reduced.urdf"
ARMS = tuple(f"arm_{s}_{i}_joint" for s in ("left", "right") for i in range(1, 8)) + \
    ("gripper_left_joint", "gripper_right_joint")
UPPER = ("torso_1_joint", "torso_2_joint", "head_1_joint", "head_2_joint") + ARMS


def _sole(side: str) -> Sole:
    # the foot mesh spans x -0.116..0.105, y +-0.067 in leg_*_6_link; its sole plane is 0.107 below the ankle
    return Sole(body=f"leg_{side}_6_link", center=(-0.0055, 0.0, -0.107), half_length=0.11, half_width=0.067,
                ankle_pitch=f"leg_{side}_5_joint", ankle_roll=f"leg_{side}_6_joint")


def talos_walker_config() -> WalkerConfig:
    soft = dict.fromkeys(ARMS, (60.0, 2.0))
    soft.update({f"leg_{s}_{i}_joint": (e / 0.05, 0.03 * e / 0.05) for s in ("left", "right")
                 for i, e in ((5, 160.0), (6, 100.0))})
    robot = UrdfRobot(urdf=URDF, root_body="base_link", root_height=1.08,
                      foot_bodies=("leg_left_6_link", "leg_right_6_link"), armature=0.05,
                      gains=gains_from_effort(URDF, saturation=0.1, damping_ratio=0.03, soft=soft))
    rest = {"arm_left_2_joint": 0.2, "arm_right_2_joint": -0.2, "arm_left_4_joint": -0.4, "arm_right_4_joint": -0.4}
    return WalkerConfig(
        robot=robot,
        soles=(_sole("left"), _sole("right")),
        pelvis="base_link",
        pelvis_height=1.0,
        height_range=(-0.1, 0.0),
        gaze=(
            GazeJoint("head.yaw", "head_2_joint", (-0.8, 0.8)),
            GazeJoint("head.pitch", "head_1_joint", (-0.2, 0.6)),
            GazeJoint("torso.pitch", "torso_2_joint", (-0.05, 0.3)),
        ),
        rest=rest,
        lock=UPPER,
        gaze_body="head_2_link",
        hands={"left": "gripper_left_base_link", "right": "gripper_right_base_link"},
        task_joints=("head_1_joint", "head_2_joint") + ARMS,
        gait=GaitConfig(step_time_calm=0.55, step_time_energetic=0.5, min_step_time=0.5, min_step_time_energetic=0.48,
                        spacing=0.24, max_forward=0.25, max_forward_energetic=0.27, max_backward=0.15,
                        max_lateral=0.16, max_turn=0.5, max_accel=(0.1, 0.08, 0.3), swing_height_calm=0.06,
                        swing_height_energetic=0.07, zmp_inset=0.02, zmp_forward=0.0, start_delay=0.6,
                        start_time=0.45),
        balance=BalanceConfig(attitude_gain=1.0, dcm_gain=1.0, com_kp=0.2, com_kd=0.05),
        sole_condim=4,
        fall_height=0.6,
    )
