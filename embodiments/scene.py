"""The MuJoCo world every embodiment lives in: floor, lights, a mocap-driven person, a capture volume.

World frame z up, ground plane z = 0. The person is kinematic (mocap): their head (hat) pose is set from a
trajectory every step and they do not collide with the robot, as a person in a mocap studio does not push
the robot in the recorded data. Outside the capture volume the person is not tracked, as in the paper's
studio: :meth:`CaptureVolume.contains` says so and observations carry the flag.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from interface import quat_from_yaw, yaw_of

HUMAN_HEAD_BODY = "human_head"
HUMAN_BODY_BODY = "human_body"
#: Where the person stands when absent from the scene (far outside every capture volume).
AWAY = np.array([50.0, 50.0, 1.7, 1.0, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class CaptureVolume:
    """Rectangle on the ground (world frame, metres) inside which the person is tracked."""

    center: tuple[float, float] = (0.0, 0.0)
    size: tuple[float, float] = (6.0, 6.0)

    def contains(self, xy: np.ndarray) -> bool:
        d = np.abs(np.asarray(xy, dtype=np.float64)[:2] - np.asarray(self.center))
        return bool(np.all(d <= 0.5 * np.asarray(self.size)))


@dataclass(frozen=True)
class SceneConfig:
    """Settings of the shared world.

    Attributes:
        timestep: physics step, s.
        capture_volume: tracked area.
        floor_half_size: half side of the floor plane, m.
        friction: sliding friction of the floor.
        human_visual: draw the person (head, hat, body).
    """

    timestep: float = 0.002
    capture_volume: CaptureVolume = CaptureVolume()
    floor_half_size: float = 15.0
    friction: float = 1.0
    human_visual: bool = True


def build_scene(robot: mujoco.MjSpec, config: SceneConfig = SceneConfig()) -> mujoco.MjSpec:
    """Add the shared world (floor, light, capture-volume marks, the person) to a robot's spec, in place.

    The robot's spec stays the owner of its names (no prefixes), so adapters address joints and bodies by
    the names their builder gave them. Returns the same spec.
    """
    spec = robot
    spec.modelname = f"autoop_scene_{robot.modelname or 'robot'}"
    spec.option.timestep = config.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.iterations = 20
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    # Offscreen rendering here is software OpenGL: no multisampling and no shadow maps keep a 640x480
    # frame near 30 ms instead of 200 ms.
    spec.visual.quality.offsamples = 0
    spec.visual.quality.shadowsize = 1024
    spec.add_texture(name="grid", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, width=512, height=512,
                     rgb1=[0.82, 0.84, 0.86], rgb2=[0.72, 0.74, 0.77])
    spec.add_material(name="floor", textures=["", "grid"], texrepeat=[1, 1], texuniform=True, reflectance=0.05)
    world = spec.worldbody
    world.add_light(name="sun", pos=[0, 0, 6], dir=[0, 0, -1], diffuse=[0.7, 0.7, 0.7], castshadow=False)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE,
                   size=[config.floor_half_size, config.floor_half_size, 0.05], material="floor",
                   friction=[config.friction, 0.005, 0.0001])
    _add_capture_volume_marks(world, config.capture_volume)
    _add_human(world, config.human_visual)
    return spec


def _add_capture_volume_marks(world: mujoco.MjsBody, volume: CaptureVolume) -> None:
    cx, cy = volume.center
    hx, hy = 0.5 * volume.size[0], 0.5 * volume.size[1]
    w = 0.015
    rgba = [0.2, 0.45, 0.9, 0.8]
    for name, pos, size in (
        ("volume_n", [cx, cy + hy, 0.001], [hx, w, 0.001]),
        ("volume_s", [cx, cy - hy, 0.001], [hx, w, 0.001]),
        ("volume_e", [cx + hx, cy, 0.001], [w, hy, 0.001]),
        ("volume_w", [cx - hx, cy, 0.001], [w, hy, 0.001]),
    ):
        world.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, pos=pos, size=size, rgba=rgba,
                       contype=0, conaffinity=0, group=1)


def _add_human(world: mujoco.MjsBody, visual: bool) -> None:
    """Two mocap bodies: the head (full pose, from the hat) and the body (ground position and yaw)."""
    head = world.add_body(name=HUMAN_HEAD_BODY, mocap=True, pos=AWAY[:3].tolist())
    body = world.add_body(name=HUMAN_BODY_BODY, mocap=True, pos=[AWAY[0], AWAY[1], 0.0])
    if not visual:
        return
    skin = [0.93, 0.78, 0.66, 1.0]
    cloth = [0.25, 0.32, 0.45, 1.0]
    kw = dict(contype=0, conaffinity=0, group=2, density=0.0)
    head.add_geom(name="human_head", type=mujoco.mjtGeom.mjGEOM_ELLIPSOID, size=[0.1, 0.08, 0.115], rgba=skin, **kw)
    head.add_geom(name="human_hat", type=mujoco.mjtGeom.mjGEOM_CYLINDER, pos=[0, 0, 0.11], size=[0.11, 0.02],
                  rgba=[0.9, 0.2, 0.15, 1.0], **kw)
    head.add_geom(name="human_nose", type=mujoco.mjtGeom.mjGEOM_SPHERE, pos=[0.09, 0, -0.01], size=[0.02],
                  rgba=skin, **kw)
    body.add_geom(name="human_torso", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, 0, 0.95, 0, 0, 1.38],
                  size=[0.17, 0, 0], rgba=cloth, **kw)
    for side, y in (("l", 0.1), ("r", -0.1)):
        body.add_geom(name=f"human_leg_{side}", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, y, 0.07, 0, y, 0.9],
                      size=[0.065, 0, 0], rgba=[0.2, 0.2, 0.25, 1.0], **kw)
        body.add_geom(name=f"human_arm_{side}", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
                      fromto=[0, 2.2 * y, 1.35, 0, 2.4 * y, 0.85], size=[0.045, 0, 0], rgba=cloth, **kw)


def look_at_xyaxes(eye: list[float], target: list[float]) -> list[float]:
    """Camera x and y axes (MuJoCo ``xyaxes``) for a camera at ``eye`` looking at ``target``, z up."""
    forward = np.asarray(target, dtype=float) - np.asarray(eye, dtype=float)
    forward /= np.linalg.norm(forward)
    x = np.cross(forward, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, forward)
    return [*x.tolist(), *y.tolist()]


class HumanMocap:
    """Sets the person's mocap bodies from a world head pose each step."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self._head = model.body(HUMAN_HEAD_BODY).mocapid[0]
        self._body = model.body(HUMAN_BODY_BODY).mocapid[0]

    def set(self, data: mujoco.MjData, pose: np.ndarray | None) -> None:
        pose = AWAY if pose is None else np.asarray(pose, dtype=np.float64)
        data.mocap_pos[self._head] = pose[:3]
        data.mocap_quat[self._head] = pose[3:]
        data.mocap_pos[self._body] = [pose[0], pose[1], 0.0]
        data.mocap_quat[self._body] = quat_from_yaw(yaw_of(pose[3:]))


def add_track_camera(spec: mujoco.MjSpec, body: str, height: float) -> None:
    """The stage camera ``track`` that ``render()`` uses: behind-left of ``body``, following its centre of
    mass, placed for a robot ``height`` m tall (at 1.32 m, G1's: 3.8 m out, 1.2 m up)."""
    k = height / 1.32
    pos = [-2.4 * k, -3.0 * k, 1.2 * k]
    spec.body(body).add_camera(name="track", mode=mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM, pos=pos,
                               xyaxes=look_at_xyaxes(pos, [0.8 * k, 0.0, -0.3 * k]), fovy=55)
