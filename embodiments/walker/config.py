"""What the generic walker needs to know about a robot: its legs and soles, its trunk, the joints the head
channels drive, its rest pose, and the gait and balance settings. One frozen dataclass per robot is all the
robot-specific code a legged humanoid from a URDF needs (see ``docs/adding-a-robot.md``).

Frames: sole points are given in their foot body's frame (m); ground-plane poses are world ``(x, y, yaw)``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from embodiments.locomotion.gait import GaitConfig
from embodiments.robot_data import UrdfRobot


@dataclass(frozen=True)
class WalkRanges:
    """The walking command ranges a robot declares: what the walker delivers on it (m/s, m/s, rad/s; the
    measured speeds are in ``benchmarks/embodiment_targets.py``'s table)."""

    vx: tuple[float, float]
    vy: tuple[float, float]
    yaw_rate: tuple[float, float]


@dataclass(frozen=True)
class Sole:
    """A foot's sole: the body it is fixed to and the rectangle it touches the floor with.

    Attributes:
        body: the foot body (the last link of the leg).
        center: centre of the sole rectangle on the floor plane, in ``body``'s frame (m). The walker
            places this point at the planned footstep.
        half_length, half_width: half extents of the rectangle along the foot's x and y axes (m).
        ankle_pitch, ankle_roll: the leg's ankle joints, where the balance feedback acts.
    """

    body: str
    center: tuple[float, float, float]
    half_length: float
    half_width: float
    ankle_pitch: str
    ankle_roll: str


@dataclass(frozen=True)
class GazeJoint:
    """A head channel's joint: ``channel`` (``head.yaw``, ``head.pitch``, ``head.roll``, ``torso.pitch``,
    ``torso.roll``) adds ``sign`` times its physical value (rad) to ``joint``, within ``limit`` (rad)."""

    channel: str
    joint: str
    limit: tuple[float, float]
    sign: float = 1.0


@dataclass(frozen=True)
class BalanceConfig:
    """Feedback on the measured state, added to the kinematic plan (SI units).

    Attributes:
        attitude_gain: stance-ankle offset per rad of trunk attitude error (ankle strategy).
        dcm_gain: ZMP shift asked of the stance ankles per metre of error of the measured divergent component
            of motion (CoM + CoM velocity / omega) against the plan's; turned into ankle angle offsets with the
            ankle actuators' stiffness and each foot's share of the load.
        com_kp, com_kd: pelvis shift per metre of measured CoM error and per m/s of its velocity error.
        reanchor_max, reanchor_max_yaw: at each landing the plan moves onto the measured stance foot by at
            most this much (m, rad); a larger drift is taken up over the following landings.
        stand_reanchor_period: while standing, the plan moves onto the measured feet this often (s).
        velocity_lead: while stepping, joint targets lead the IK solution by this much of its velocity (s).
    """

    attitude_gain: float = 1.0
    dcm_gain: float = 0.0
    com_kp: float = 0.5
    com_kd: float = 0.05
    reanchor_max: float = 0.05
    reanchor_max_yaw: float = 0.15
    stand_reanchor_period: float = 0.5
    velocity_lead: float = 0.02


@dataclass(frozen=True)
class WalkerConfig:
    """A robot for the generic walker.

    Attributes:
        robot: the URDF and its PD gains (``embodiments.robot_data``).
        soles: left then right sole.
        pelvis: the floating base body (the IK places it; its height is ``pelvis_height``). The balance
            feedback measures its attitude.
        pelvis_height: height of the pelvis frame above the floor while walking and standing (m): sets the
            knee bend.
        height_range: stand-mode offsets of the pelvis height ``head.height`` may ask for (m).
        gaze: the head channels' joints (a robot without a neck turns its waist).
        upper_slew: how fast the locked joints (waist, arms, neck) follow the head channels and joint-space
            clips (rad/s per joint). A heavy trunk whipped about unsettles the legs: G1 uses 0.75.
        rest: joint angles (rad) of the joints the legs' IK does not set (arms, waist), by name.
        stand_seed: joint angles (rad) the standing pose's IK starts from, by name: bent knees keep it off the
            straight-leg singularity where a robot's zero pose has straight legs (G1's does).
        lock: joints held at ``rest`` plus gaze and clip offsets, never moved by the IK (the upper body).
        gaze_body, hands, task_joints: how task-space behaviors (:mod:`embodiments.task_space`) play: the
            body whose orientation is the gaze, the hand bodies by side, and the joints the retargeter may
            move (a subset of ``lock``). Empty ``gaze_body``: the robot plays no task-space behavior.
        behavior_min_steps: a behavior that steps (``spin``, ``stomp``) takes at least this many steps
            before the walker comes to a stand, if its clip ends first. G1's start (0.5 s delay and the ZMP
            shift) took 0.85 s of its 1 s ``stomp``: stopped mid-start it twisted, and fell when the operator
            walked next.
        dt: controller period (s).
        gait: footsteps and timing.
        balance: feedback gains.
        ik_iterations: differential-IK iterations per tick (each integrates one ``dt``).
        sole_condim: MuJoCo contact dimensionality of the sole boxes (3: sliding friction; 4 adds torsional).
        sole_friction: sliding friction coefficient of the soles on the floor.
        fall_height: the robot has fallen when the pelvis is below this height (m) ...
        fall_tilt: ... or the trunk tilts more than this from upright (rad).
    """

    robot: UrdfRobot
    soles: tuple[Sole, Sole]
    pelvis: str
    pelvis_height: float
    height_range: tuple[float, float] = (0.0, 0.0)
    gaze: tuple[GazeJoint, ...] = ()
    upper_slew: float = 1.5
    rest: Mapping[str, float] = field(default_factory=dict)
    stand_seed: Mapping[str, float] = field(default_factory=dict)
    lock: tuple[str, ...] = ()
    gaze_body: str = ""
    hands: Mapping[str, str] = field(default_factory=dict)
    task_joints: tuple[str, ...] = ()
    behavior_min_steps: int = 2
    dt: float = 0.01
    gait: GaitConfig = field(default_factory=GaitConfig)
    balance: BalanceConfig = field(default_factory=BalanceConfig)
    ik_iterations: int = 1
    sole_condim: int = 3
    sole_friction: float = 1.0
    fall_height: float = 0.4
    fall_tilt: float = 0.8
