"""The browser view: the session's MuJoCo scene in a web page (viser), with the status and the controls beside
it, for a headless lab machine (open it through an SSH tunnel: :meth:`BrowserView.instructions`).

The scene is drawn from the robot's compiled ``MjModel`` (world frame, z up, metres): every geom of the
groups MuJoCo's viewer shows by default (0, 1, 2) becomes one static mesh under a frame per body (boxes,
spheres, capsules, cylinders, ellipsoids and meshes from their MuJoCo sizes; the plane as a grid), so one
tick moves only the body frames that moved (``xpos``/``xquat``). The person is the scene's mocap head.
The model's plan ahead is a green line on the ground (:func:`autoop.teleop.play.plan_path`).

Why not mjviser (a MuJoCo viewer built on viser): its per-frame update (``update_from_mjdata``) took a
p50 of 10 ms and a p99 of 31 ms on g1 on one core here, more than half the 20 ms tick, and it brings its own
simulation GUI; this module pushes only moved body poses, from its own thread, at ``fps``.

Threads: the observer call (:meth:`BrowserView.__call__`) only copies the body poses and the status (a few
microseconds) and wakes the drawing thread, which sends the newest copy (older ones are dropped: the page
shows the session's present, at most ``fps`` times a second). GUI callbacks run in viser's threads and only
make :class:`~autoop.teleop.play.PlayControls` requests, which the loop applies at its next tick.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from autoop.teleop.viewers import Status, StatusBoard, ViewerError

if TYPE_CHECKING:
    from autoop.teleop.play import PlayControls
    from autoop.teleop.session import TickInfo

#: The geom groups drawn (MuJoCo's viewer shows 0-2 by default; 3+ hold collision shapes).
GROUPS: tuple[int, ...] = (0, 1, 2)
#: A body frame is re-sent when it moved more than this (m, and quaternion components).
MOVE_TOL: float = 1e-4


@dataclass(frozen=True)
class _Snapshot:
    """What one tick leaves for the drawing thread."""

    model: Any
    xpos: np.ndarray
    xquat: np.ndarray
    status: Status
    plan: np.ndarray | None


def geom_mesh(model: Any, g: int) -> tuple[np.ndarray, np.ndarray] | None:
    """Vertices ``(V, 3)`` (geom frame, m) and faces ``(F, 3)`` of geom ``g``; None for a plane or a type not
    drawn (height fields, SDFs)."""
    import mujoco
    import trimesh

    t, size = int(model.geom_type[g]), np.asarray(model.geom_size[g], dtype=np.float64)
    G = mujoco.mjtGeom
    if t == G.mjGEOM_BOX:
        m = trimesh.creation.box(extents=2 * size)
    elif t == G.mjGEOM_SPHERE:
        m = trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    elif t == G.mjGEOM_CAPSULE:
        m = trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[12, 12])
    elif t == G.mjGEOM_CYLINDER:
        m = trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=16)
    elif t == G.mjGEOM_ELLIPSOID:
        m = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        m.vertices = m.vertices * size
    elif t == G.mjGEOM_MESH:
        mid = int(model.geom_dataid[g])
        va, vn = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
        fa, fn = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
        return (np.asarray(model.mesh_vert[va:va + vn], dtype=np.float32),
                np.asarray(model.mesh_face[fa:fa + fn], dtype=np.int32))
    else:
        return None
    return np.asarray(m.vertices, dtype=np.float32), np.asarray(m.faces, dtype=np.int32)


def _rgb(model: Any, g: int) -> tuple[tuple[int, int, int], float]:
    mat = int(model.geom_matid[g])
    rgba = model.mat_rgba[mat] if mat >= 0 else model.geom_rgba[g]
    return tuple(int(round(255 * float(c))) for c in rgba[:3]), float(rgba[3])  # type: ignore[return-value]


class _Scene:
    """The viser nodes of one robot's scene (built once per ``MjModel``; removed when the robot changes)."""

    def __init__(self, server: Any, model: Any) -> None:
        import mujoco

        self.model = model
        self.handles: list[Any] = []
        shown = [g for g in range(model.ngeom) if int(model.geom_group[g]) in GROUPS and _rgb(model, g)[1] > 0]
        self.bodies = np.array(sorted({int(model.geom_bodyid[g]) for g in shown}), dtype=int)
        self.frames: dict[int, Any] = {}
        for b in self.bodies:
            self.frames[int(b)] = server.scene.add_frame(f"/scene/body{b}", show_axes=False)
        self.handles += list(self.frames.values())
        for g in shown:
            b = int(model.geom_bodyid[g])
            color, alpha = _rgb(model, g)
            name = f"/scene/body{b}/geom{g}"
            pos, quat = tuple(model.geom_pos[g]), tuple(model.geom_quat[g])
            if int(model.geom_type[g]) == mujoco.mjtGeom.mjGEOM_PLANE:
                half = model.geom_size[g][:2]
                w, h = (2 * half[0], 2 * half[1]) if half[0] > 0 and half[1] > 0 else (20.0, 20.0)
                self.handles.append(server.scene.add_grid(name, width=float(w), height=float(h), cell_size=0.5,
                                                          plane_color=color, plane_opacity=0.6, position=pos,
                                                          wxyz=quat))
                continue
            mesh = geom_mesh(model, g)
            if mesh is None:
                continue
            self.handles.append(server.scene.add_mesh_simple(
                name, mesh[0], mesh[1], color=color, opacity=None if alpha >= 1 else alpha, position=pos,
                wxyz=quat, flat_shading=False))
        self.sent_pos = np.full((len(self.bodies), 3), np.inf)
        self.sent_quat = np.full((len(self.bodies), 4), np.inf)

    def move(self, xpos: np.ndarray, xquat: np.ndarray) -> int:
        """Send the body frames that moved; how many were sent."""
        pos, quat = xpos[self.bodies], xquat[self.bodies]
        moved = np.flatnonzero((np.abs(pos - self.sent_pos).max(axis=1) > MOVE_TOL)
                               | (np.abs(quat - self.sent_quat).max(axis=1) > MOVE_TOL))
        for i in moved:
            h = self.frames[int(self.bodies[i])]
            h.position = pos[i]
            h.wxyz = quat[i]
        self.sent_pos[moved], self.sent_quat[moved] = pos[moved], quat[moved]
        return len(moved)

    def remove(self) -> None:
        for h in reversed(self.handles):
            h.remove()
        self.handles.clear()


class BrowserView:
    """The session in a browser (see the module docstring). Serves on ``host:port`` (127.0.0.1 by default:
    reach it from another machine through an SSH tunnel, never by opening the port); ``port`` 0 takes a free
    one. ``controls``: a play session's :class:`~autoop.teleop.play.PlayControls` (mood, policy, robot,
    pause, quit); None shows the session without controls (``autoop teleop``)."""

    def __init__(self, controls: PlayControls | None = None, port: int = 8080, host: str = "127.0.0.1",
                 fps: float = 25.0) -> None:
        try:
            import viser
        except ImportError as e:  # pragma: no cover - viser is a dependency
            raise ViewerError("the browser view needs viser (pip install viser)") from e
        if not (math.isfinite(fps) and fps > 0):
            raise ViewerError(f"fps must be a positive number, got {fps!r}")
        self.controls = controls
        self.period = 1.0 / fps
        try:
            self.server = viser.ViserServer(host=host, port=port, verbose=False)
        except OSError as e:
            raise ViewerError(f"cannot serve the browser view on {host}:{port}: {e}") from e
        self.host, self.port = host, int(self.server.get_port())
        self.server.gui.configure_theme(control_width="large", dark_mode=False)
        self.server.scene.set_up_direction("+z")
        self.server.initial_camera.position = (-1.0, -2.6, 1.5)  # behind the robot's left, the person ahead
        self.server.initial_camera.look_at = (1.0, 0.0, 0.4)
        self._board = StatusBoard()
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._latest: _Snapshot | None = None
        self._scene: _Scene | None = None
        self._plan_handle: Any = None
        self.frames_drawn = 0
        self._status = self.server.gui.add_markdown("**AutoOp** waiting for the first tick ...")
        if controls is not None:
            self._add_controls(controls)
        self._thread = threading.Thread(target=self._draw_loop, name="autoop-browser-view", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------------------------------- page
    def url(self) -> str:
        return f"http://{'localhost' if self.host in ('127.0.0.1', 'localhost') else self.host}:{self.port}"

    def instructions(self) -> list[str]:
        """What to tell the participant: the URL, and the SSH tunnel from their own machine."""
        return [f"browser view: {self.url()}",
                (f"from another machine: ssh -L {self.port}:localhost:{self.port} <this host>, then open "
                 f"http://localhost:{self.port}")]

    def _add_controls(self, controls: PlayControls) -> None:
        gui = self.server.gui
        state = controls.state()
        with gui.add_folder("Controls"):
            mood = gui.add_dropdown("mood", controls.moods, initial_value=state.mood)
            policy = gui.add_dropdown("policy", controls.policies, initial_value=state.policy)
            robot = gui.add_dropdown("robot", controls.robots, initial_value=state.embodiment)
            paused = gui.add_checkbox("paused", initial_value=state.paused)
            quit_ = gui.add_button("quit")
        self._shown = state
        self._inputs = {"mood": mood, "policy": policy, "embodiment": robot, "paused": paused}

        def on(field: str, handle: Any) -> None:
            @handle.on_update
            def _(_event: Any) -> None:
                controls.request(**{field: handle.value})

        for f, h in self._inputs.items():
            on(f, h)

        @quit_.on_click
        def _(_event: Any) -> None:
            controls.stop()

    # ------------------------------------------------------------------------------------------- ticks
    def __call__(self, info: TickInfo) -> None:
        status = self._board.update(info)
        robot = info.robot
        snap = _Snapshot(robot.model, robot.data.xpos.copy(), robot.data.xquat.copy(), status,
                         None if info.plan_path is None else np.array(info.plan_path))
        with self._lock:
            self._latest = snap
        self._wake.set()

    def _draw_loop(self) -> None:
        last = -math.inf
        while not self._stop.is_set():
            if not self._wake.wait(timeout=0.2):
                continue
            wait = last + self.period - time.perf_counter()
            if wait > 0 and self._stop.wait(wait):
                break
            self._wake.clear()
            with self._lock:
                snap, self._latest = self._latest, None
            if snap is None:
                continue
            last = time.perf_counter()
            self._draw(snap)

    def _draw(self, snap: _Snapshot) -> None:
        server = self.server
        with server.atomic():
            if self._scene is None or self._scene.model is not snap.model:
                if self._scene is not None:
                    self._scene.remove()
                self._scene = _Scene(server, snap.model)
            self._scene.move(snap.xpos, snap.xquat)
            if snap.plan is not None and len(snap.plan) >= 2:
                segs = np.stack([snap.plan[:-1], snap.plan[1:]], axis=1).astype(np.float32)
                self._plan_handle = server.scene.add_line_segments("/plan", segs, colors=(20, 170, 60),
                                                                   thickness=0.03)
            elif self._plan_handle is not None:
                self._plan_handle.remove()
                self._plan_handle = None
            self._status.content = _markdown(snap.status, self.controls)
            if self.controls is not None:
                self._sync_inputs(self.controls)
        self.frames_drawn += 1

    def _sync_inputs(self, controls: PlayControls) -> None:
        """Show what the session applied when it changed (a device button may have changed it); a field the
        page itself just changed already shows its value."""
        state = controls.state()
        if state == self._shown:
            return
        for f, h in self._inputs.items():
            v = getattr(state, f)
            if getattr(self._shown, f) != v and h.value != v:
                h.value = v
        self._shown = state

    def close(self) -> None:
        self._stop.set()
        self._wake.set()
        self._thread.join(timeout=5.0)
        self.server.stop()


def _markdown(status: Status, controls: PlayControls | None) -> str:
    paused = controls is not None and controls.state().paused
    rows = "\n".join(f"| {line.split(': ', 1)[0]} | {line.split(': ', 1)[1]} |" for line in status.lines())
    head = "**AutoOp play**" if controls is not None else "**AutoOp teleop**"
    return f"{head}{' (paused)' if paused else ''}\n\n| | |\n|---|---|\n{rows}\n"
