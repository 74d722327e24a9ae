"""G1 on the generic walker: the whole robot-specific part is this config (soles, trunk, gaze joints, rest
pose, gains from the URDF's effort limits, gait sizes)."""

from __future__ import annotations

from embodiments.g1.model import ARM_JOINTS, WAIST_JOINTS
from embodiments.locomotion.gait import GaitConfig
from embodiments.robot_data import UrdfRobot, gains_from_effort
from embodiments.walker.config import BalanceConfig, GazeJoint, Sole, WalkerConfig

URDF = "robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"


def _sole(side: str) -> Sole:
    # the URDF's four contact spheres (r 5 mm) sit at x -0.05..0.12, y +-0.025..0.03, z -0.03 in the ankle-roll
    # link: the sole is the rectangle under them
    return Sole(body=f"{side}_ankle_roll_link", center=(0.035, 0.0, -0.035), half_length=0.085, half_width=0.0275,
                ankle_pitch=f"{side}_ankle_pitch_joint", ankle_roll=f"{side}_ankle_roll_joint")


def g1_walker_config() -> WalkerConfig:
    # legs and waist saturate their torque at 0.1 rad of error; the ankles (35 Nm) at 0.05 rad: softer, G1 swayed
    # on them like an inverted pendulum on springs; the arms carry only themselves
    soft = dict.fromkeys(ARM_JOINTS, (40.0, 1.0))
    soft.update({f"{s}_ankle_{a}_joint": (35.0 / 0.05, 0.03 * 35.0 / 0.05) for s in ("left", "right")
                 for a in ("pitch", "roll")})
    robot = UrdfRobot(urdf=URDF, root_body="pelvis", root_height=0.793,
                      foot_bodies=("left_ankle_roll_link", "right_ankle_roll_link"),
                      gains=gains_from_effort(URDF, saturation=0.1, damping_ratio=0.03, soft=soft))
    rest = {f"{s}_elbow_joint": 0.4 for s in ("left", "right")}
    rest.update({"left_shoulder_roll_joint": 0.15, "right_shoulder_roll_joint": -0.15})
    return WalkerConfig(
        robot=robot,
        soles=(_sole("left"), _sole("right")),
        pelvis="pelvis",
        pelvis_height=0.72,
        height_range=(-0.08, 0.0),
        gaze=(
            GazeJoint("head.yaw", "waist_yaw_joint", (-0.5, 0.5)),
            GazeJoint("head.pitch", "waist_pitch_joint", (-0.06, 0.3)),
            GazeJoint("torso.pitch", "waist_pitch_joint", (-0.06, 0.3)),
            GazeJoint("head.roll", "waist_roll_joint", (-0.15, 0.15)),
            GazeJoint("torso.roll", "waist_roll_joint", (-0.15, 0.15)),
        ),
        upper_slew=0.75,
        rest=rest,
        stand_seed={"left_knee_joint": 0.3, "right_knee_joint": 0.3},
        lock=WAIST_JOINTS + ARM_JOINTS,
        # no neck: the torso is the gaze, the waist turns it
        gaze_body="torso_link",
        hands={"left": "left_rubber_hand", "right": "right_rubber_hand"},
        task_joints=WAIST_JOINTS + ARM_JOINTS,
        gait=GaitConfig(step_time_calm=0.45, step_time_energetic=0.4, min_step_time=0.4, min_step_time_energetic=0.38,
                        spacing=0.22, max_forward=0.25, max_forward_energetic=0.27, max_backward=0.15,
                        max_lateral=0.16, max_turn=0.65, max_accel=(0.15, 0.1, 0.4), swing_height_calm=0.06,
                        swing_height_energetic=0.07, zmp_inset=0.02, zmp_forward=0.0, start_delay=0.5),
        balance=BalanceConfig(attitude_gain=1.0, dcm_gain=1.0, com_kp=0.2, com_kd=0.05),
        sole_condim=4,
        fall_height=0.45,
    )
