"""The browser view: the session's MuJoCo scene in a web page (viser), with the status and the controls beside
it, for a headless lab machine (open it through an SSH tunnel: :meth:`BrowserView.instructions`).

The scene is drawn from the robot's compiled ``MjModel`` (world frame, z up, metres): every geom of the
groups MuJoCo's viewer shows by default (0, 1, 2) becomes one static mesh under a frame per body (boxes,
spheres, capsules, cylinders, ellipsoids and meshes from their MuJoCo sizes; the plane as a grid), so one
tick moves only the body frames that moved (``xpos``/``xquat``). The person is the scene's mocap head.
The model's plan ahead is a green line on the ground (:func:`autoop.teleop.play.plan_path`).

Why not mjviser (a MuJoCo viewer built on viser): its per-frame update (``update_from_mjdata``) took a
p50 of 10 ms and a p99 of 31 ms on g1 on one core here, more than half the 20 ms tick, and it brings its own
simulation GUI; this module pushes only moved body poses, at ``fps``.

Process: the viser server and all drawing run in a process of their own (``multiprocessing``, ``spawn``
context, so it inherits none of the simulator's state), not in a thread of the session: a drawing thread
held the session's interpreter lock while viser serialized the poses (about 80 us a pose), and on one core
the loop's p99 tick went from 9-18 ms to 30-540 ms (docs/play.md). The child gets the scene as plain arrays,
extracted in the session (:func:`scene_arrays`: per geom its mesh vertices and faces, colour, pose in its
body, body id; 25-35 ms for g1, in the first tick and in the tick after a robot switch).

Queues, session to view: each tick :meth:`BrowserView.__call__` updates the status, and at most ``fps`` times a
second copies ``xpos``/``xquat``, the status, the plan and the controls' state into one small message (a few
kB), pickles it and writes it to a pipe, in the loop's own thread, without waiting: a semaphore counts the
messages the view has not taken yet (at most :data:`QUEUE_SIZE`, which always fit in the pipe's buffer), and
when they are all in flight the tick's message is dropped, not pickled (the page shows the session's present,
at most ``fps`` times a second; a slow page never slows the loop). Not a ``multiprocessing.Queue`` for the
ticks: its feeder thread would compete with the loop for the interpreter lock on the session's core. The
scene goes on a queue of its own (big, rare, never dropped). View to session: the page's controls (mood,
policy, robot, pause, quit) send change requests on a second queue; a listener thread of the session (asleep
on the queue, so it costs the loop nothing) makes them :class:`~autoop.teleop.play.PlayControls` requests,
which the loop applies at its next tick boundary, paused or not.

Affinity: a process started under ``taskset -c 0`` passes that CPU mask on to its children, so the view
would share the session's one core after all. The child therefore widens its mask
(``os.sched_setaffinity``) to all the machine's CPUs less the session's when the session was pinned to some
of them (all of them when it was not, or when no other is left).

Start-up and shutdown: the constructor waits (up to :data:`START_TIMEOUT_S`) for the child to say it serves
(its port) or why it cannot (viser missing, or the server failing to start; a taken port is not one: viser
takes the next free one): that reaches the caller as a :class:`~autoop.teleop.viewers.ViewerError` before the
session starts, and so does a child that neither serves nor fails in time (it is terminated). :meth:`BrowserView.close` asks the
child to stop, joins it (terminating it when it does not stop in time); the child also stops by itself when
the session's process is gone (it watches ``os.getppid()``) and is a daemon process.

``spawn`` starts a fresh interpreter that imports the session's main module again, so a script that makes a
:class:`BrowserView` needs the ``if __name__ == "__main__":`` guard (``python -m autoop`` has it; a package's
``__main__`` is not imported again).
"""

from __future__ import annotations

import contextlib
import math
import os
import pickle
import queue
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
#: How long the constructor waits for the view's process to serve (s; a spawned interpreter imports viser).
START_TIMEOUT_S: float = 60.0
#: How long :meth:`BrowserView.close` waits for the view's process to stop before terminating it (s).
STOP_TIMEOUT_S: float = 5.0
#: Tick messages in flight to the view's process at most; more are dropped. A tick message is a few kB
#: (g1: about 6 kB), so this many always fit in the pipe's buffer (64 kB on Linux) and a send never waits.
QUEUE_SIZE: int = 2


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


@dataclass(frozen=True)
class GeomArrays:
    """One drawn geom as plain data (what the view's process needs to rebuild it): a mesh (``vertices``
    ``(V, 3)`` float32 in the geom frame, ``faces`` ``(F, 3)`` int32) or a grid (``grid``: width, height, m);
    its pose in its body's frame, its colour (0-255) and opacity."""

    geom: int
    body: int
    pos: tuple[float, ...]
    quat: tuple[float, ...]
    color: tuple[int, int, int]
    alpha: float
    grid: tuple[float, float] | None = None
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None


@dataclass(frozen=True)
class SceneArrays:
    """One robot's scene as plain data (:func:`scene_arrays`); ``key`` tells the ticks which scene they move."""

    key: int
    bodies: np.ndarray
    geoms: tuple[GeomArrays, ...]


@dataclass(frozen=True)
class _Tick:
    """What one tick sends to the view's process (a few kB)."""

    scene: int
    xpos: np.ndarray
    xquat: np.ndarray
    status: Status
    plan: np.ndarray | None
    state: tuple[str, str, str, bool] | None  # the controls' applied mood, policy, robot, paused


def scene_arrays(model: Any, key: int = 0) -> SceneArrays:
    """The drawn geoms of ``model`` (groups :data:`GROUPS`, not transparent) as plain arrays."""
    import mujoco

    shown = [g for g in range(model.ngeom) if int(model.geom_group[g]) in GROUPS and _rgb(model, g)[1] > 0]
    bodies = np.array(sorted({int(model.geom_bodyid[g]) for g in shown}), dtype=int)
    geoms = []
    for g in shown:
        color, alpha = _rgb(model, g)
        base = dict(geom=g, body=int(model.geom_bodyid[g]), pos=tuple(float(v) for v in model.geom_pos[g]),
                    quat=tuple(float(v) for v in model.geom_quat[g]), color=color, alpha=alpha)
        if int(model.geom_type[g]) == mujoco.mjtGeom.mjGEOM_PLANE:
            half = model.geom_size[g][:2]
            w, h = (2 * float(half[0]), 2 * float(half[1])) if half[0] > 0 and half[1] > 0 else (20.0, 20.0)
            geoms.append(GeomArrays(**base, grid=(w, h)))
            continue
        mesh = geom_mesh(model, g)
        if mesh is not None:
            geoms.append(GeomArrays(**base, vertices=mesh[0], faces=mesh[1]))
    return SceneArrays(key, bodies, tuple(geoms))


class _Scene:
    """The viser nodes of one robot's scene (built once per :class:`SceneArrays`; removed when it changes)."""

    def __init__(self, server: Any, scene: SceneArrays) -> None:
        self.key = scene.key
        self.bodies = scene.bodies
        self.handles: list[Any] = []
        self.frames: dict[int, Any] = {}
        for b in self.bodies:
            self.frames[int(b)] = server.scene.add_frame(f"/scene/body{b}", show_axes=False)
        self.handles += list(self.frames.values())
        for g in scene.geoms:
            name = f"/scene/body{g.body}/geom{g.geom}"
            if g.grid is not None:
                self.handles.append(server.scene.add_grid(name, width=g.grid[0], height=g.grid[1], cell_size=0.5,
                                                          plane_color=g.color, plane_opacity=0.6, position=g.pos,
                                                          wxyz=g.quat))
            else:
                self.handles.append(server.scene.add_mesh_simple(
                    name, g.vertices, g.faces, color=g.color, opacity=None if g.alpha >= 1 else g.alpha,
                    position=g.pos, wxyz=g.quat, flat_shading=False))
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
    pause, quit); None shows the session without controls (``autoop teleop``).

    ``frames_sent``: tick messages put on the queue; ``frames_drawn``: those the view's process drew (it
    reports every second or so, and when it stops)."""

    def __init__(self, controls: PlayControls | None = None, port: int = 8080, host: str = "127.0.0.1",
                 fps: float = 25.0) -> None:
        import importlib.util
        import multiprocessing

        if importlib.util.find_spec("viser") is None:  # pragma: no cover - viser is a dependency
            raise ViewerError("the browser view needs viser (pip install viser)")
        if not (math.isfinite(fps) and fps > 0):
            raise ViewerError(f"fps must be a positive number, got {fps!r}")
        import trimesh  # noqa: F401 - imported now (0.6 s), not in the first tick (scene_arrays needs it)

        self.controls = controls
        self.period = 1.0 / fps
        self.host = host
        self.frames_sent = self.frames_drawn = 0
        self._board = StatusBoard()
        self._model: Any = None
        self._key = 0
        self._next = -math.inf  # when the next tick message is due (perf_counter s)
        self._closed = False
        self._lost = False
        ctx = multiprocessing.get_context("spawn")
        # Ticks: a pipe written by the loop's own thread, with a semaphore counting the messages in flight
        # (not a multiprocessing.Queue: its feeder thread would take the interpreter lock from the loop, and
        # on a busy core wait for the scheduler while holding it).
        rx, self._ticks = ctx.Pipe(duplex=False)
        self._slots = ctx.BoundedSemaphore(QUEUE_SIZE)
        self._scenes = ctx.Queue()  # big and rare (the first tick, a robot switch): a queue's feeder thread
        self._back = ctx.Queue()
        self._stop = ctx.Event()
        for q in (self._scenes, self._back):
            q.cancel_join_thread()  # never wait at exit for a view that is gone to take its messages
        gui = None
        if controls is not None:
            s = controls.state()
            gui = {"moods": controls.moods, "policies": controls.policies, "robots": controls.robots,
                   "state": (s.mood, s.policy, s.embodiment, s.paused)}
        cfg = {"host": host, "port": int(port), "ppid": os.getpid(), "session_cpus": _cpus(), "controls": gui}
        self._proc = ctx.Process(target=_serve, args=(cfg, rx, self._slots, self._scenes, self._back, self._stop),
                                 name="autoop-browser-view", daemon=True)
        self._proc.start()
        rx.close()  # the child's end: with the child gone, a send fails (EPIPE) instead of waiting
        try:
            self.port = self._wait_ready()
        except BaseException:
            self._shutdown()
            raise
        self._listener = threading.Thread(target=self._listen, name="autoop-browser-view-requests", daemon=True)
        self._listener.start()

    def _wait_ready(self) -> int:
        deadline = time.monotonic() + START_TIMEOUT_S
        while True:
            try:
                kind, value = self._back.get(timeout=0.2)
            except queue.Empty:
                if not self._proc.is_alive():
                    raise ViewerError(f"the browser view's process ended before serving (exit code "
                                      f"{self._proc.exitcode})") from None
                if time.monotonic() > deadline:
                    raise ViewerError(f"the browser view's process did not serve within {START_TIMEOUT_S:.0f} s"
                                      ) from None
                continue
            if kind == "ready":
                return int(value)
            if kind == "error":
                raise ViewerError(value)

    # ------------------------------------------------------------------------------------------- page
    def url(self) -> str:
        return f"http://{'localhost' if self.host in ('127.0.0.1', 'localhost') else self.host}:{self.port}"

    def instructions(self) -> list[str]:
        """What to tell the participant: the URL, and the SSH tunnel from their own machine."""
        return [f"browser view: {self.url()}",
                (f"from another machine: ssh -L {self.port}:localhost:{self.port} <this host>, then open "
                 f"http://localhost:{self.port}")]

    def _listen(self) -> None:
        """The page's requests, in the session's process (asleep on the queue between them)."""
        from autoop.errors import AutoOpError

        while True:
            try:
                kind, value = self._back.get()
            except (EOFError, OSError, ValueError):
                return
            if kind == "request" and self.controls is not None:
                with contextlib.suppress(AutoOpError):  # the page offers only known names
                    self.controls.request(**value)
            elif kind == "stop" and self.controls is not None:
                self.controls.stop()
            elif kind == "drawn":
                self.frames_drawn = int(value)
            elif kind == "end":
                return

    # ------------------------------------------------------------------------------------------- ticks
    def __call__(self, info: TickInfo) -> None:
        status = self._board.update(info)  # every tick: the behavior playing, the tick times
        now = time.perf_counter()
        if now < self._next or self._closed or self._lost:
            return
        if not self._proc.is_alive():
            self._lost = True  # the view is gone (killed); the session goes on without it
            return
        if not self._slots.acquire(block=False):
            return  # the view has not taken the last ones: drop this one, try again next tick
        robot = info.robot
        if robot.model is not self._model:  # the first tick, or a new robot: its scene, once
            self._key += 1
            self._scenes.put(scene_arrays(robot.model, self._key))
            self._model = robot.model
        state = None
        if self.controls is not None:
            s = self.controls.state()
            state = (s.mood, s.policy, s.embodiment, s.paused)
        msg = _Tick(self._key, robot.data.xpos.copy(), robot.data.xquat.copy(), status,
                    None if info.plan_path is None else np.array(info.plan_path), state)
        try:
            self._ticks.send_bytes(pickle.dumps(msg, protocol=pickle.HIGHEST_PROTOCOL))
        except OSError:
            self._lost = True  # the view is gone
            return
        self._next = max(self._next + self.period, now - self.period)  # fps on average, no burst after a gap
        self.frames_sent += 1

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        self._shutdown()
        self._back.put(("end", None))
        self._listener.join(timeout=2.0)

    def _shutdown(self) -> None:
        self._stop.set()
        self._proc.join(timeout=STOP_TIMEOUT_S)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=2.0)
        if self._proc.is_alive():  # pragma: no cover - ignores SIGTERM
            self._proc.kill()
            self._proc.join(timeout=2.0)
        self._ticks.close()


def _cpus() -> list[int]:
    try:
        return sorted(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return []


def _widen_affinity(session_cpus: list[int]) -> None:
    """Leave the session's CPUs to the session (see the module docstring): all CPUs less the session's when
    the session was pinned to some of them and others are left; all of them otherwise."""
    if not hasattr(os, "sched_setaffinity"):  # pragma: no cover - not Linux
        return
    every = set(range(os.cpu_count() or 1))
    others = every - set(session_cpus)
    for mask in ((others, every) if session_cpus and others else (every,)):
        try:
            os.sched_setaffinity(0, mask)
            return
        except OSError:  # none of them allowed here (a cgroup's cpuset): try the next
            continue


# ----------------------------------------------------------------------------------- the view's process
def _serve(cfg: dict[str, Any], ticks: Any, slots: Any, scenes: Any, back: Any, stop: Any) -> None:
    """The view's process: serve, then draw the ticks until told to stop or the session is gone."""
    _widen_affinity(cfg["session_cpus"])
    host, port = cfg["host"], cfg["port"]
    try:
        import viser
    except ImportError:  # pragma: no cover - viser is a dependency
        back.put(("error", "the browser view needs viser (pip install viser)"))
        return
    try:
        server = viser.ViserServer(host=host, port=port, verbose=False)
    except OSError as e:
        back.put(("error", f"cannot serve the browser view on {host}:{port}: {e}"))
        return
    except Exception as e:  # noqa: BLE001 - whatever it is, the session must hear it
        back.put(("error", f"cannot serve the browser view on {host}:{port}: {type(e).__name__}: {e}"))
        return
    view = None
    try:
        view = _View(server, cfg["controls"], back)
        back.put(("ready", int(server.get_port())))
        view.run(ticks, slots, scenes, stop, cfg["ppid"])
    finally:
        if view is not None:
            back.put(("drawn", view.frames_drawn))
        server.stop()


class _View:
    """The page's content in the view's process: the scene, the plan, the status and the controls."""

    def __init__(self, server: Any, controls: dict[str, Any] | None, back: Any) -> None:
        self.server = server
        self.back = back
        self.frames_drawn = 0
        self._scene: _Scene | None = None
        self._plan_handle: Any = None
        self._play = controls is not None
        server.gui.configure_theme(control_width="large", dark_mode=False)
        server.scene.set_up_direction("+z")
        server.initial_camera.position = (-1.0, -2.6, 1.5)  # behind the robot's left, the person ahead
        server.initial_camera.look_at = (1.0, 0.0, 0.4)
        self._status = server.gui.add_markdown("**AutoOp** waiting for the first tick ...")
        if controls is not None:
            self._add_controls(controls)

    def _add_controls(self, controls: dict[str, Any]) -> None:
        gui = self.server.gui
        mood0, policy0, robot0, paused0 = controls["state"]
        with gui.add_folder("Controls"):
            mood = gui.add_dropdown("mood", controls["moods"], initial_value=mood0)
            policy = gui.add_dropdown("policy", controls["policies"], initial_value=policy0)
            robot = gui.add_dropdown("robot", controls["robots"], initial_value=robot0)
            paused = gui.add_checkbox("paused", initial_value=paused0)
            quit_ = gui.add_button("quit")
        self._shown = tuple(controls["state"])
        self._inputs = {"mood": mood, "policy": policy, "embodiment": robot, "paused": paused}
        back = self.back

        def on(field: str, handle: Any) -> None:
            @handle.on_update
            def _(_event: Any) -> None:
                back.put(("request", {field: handle.value}))

        for f, h in self._inputs.items():
            on(f, h)

        @quit_.on_click
        def _(_event: Any) -> None:
            back.put(("stop", None))

    def run(self, ticks: Any, slots: Any, scenes: Any, stop: Any, ppid: int) -> None:
        reported = time.monotonic()
        while not stop.is_set() and os.getppid() == ppid:  # a new parent: the session's process is gone
            try:
                if not ticks.poll(0.2):
                    continue
                data = None
                while ticks.poll(0):  # the newest only
                    data = ticks.recv_bytes()
                    slots.release()
            except (EOFError, OSError):
                return  # the session closed its end
            self._draw(pickle.loads(data), scenes)
            if time.monotonic() - reported > 1.0:
                reported = time.monotonic()
                self.back.put(("drawn", self.frames_drawn))

    def _take_scene(self, key: int, scenes: Any) -> SceneArrays | None:
        """The scene ``key`` from its queue (the session put it there before the tick that needs it)."""
        while True:
            try:
                scene = scenes.get(timeout=1.0)
            except queue.Empty:
                return None
            if scene.key == key:
                return scene

    def _draw(self, msg: _Tick, scenes: Any) -> None:
        server = self.server
        if self._scene is None or self._scene.key != msg.scene:
            scene = self._take_scene(msg.scene, scenes)
            if scene is None:
                return
            with server.atomic():
                if self._scene is not None:
                    self._scene.remove()
                self._scene = _Scene(server, scene)
        with server.atomic():
            self._scene.move(msg.xpos, msg.xquat)
            if msg.plan is not None and len(msg.plan) >= 2:
                segs = np.stack([msg.plan[:-1], msg.plan[1:]], axis=1).astype(np.float32)
                self._plan_handle = server.scene.add_line_segments("/plan", segs, colors=(20, 170, 60),
                                                                   thickness=0.03)
            elif self._plan_handle is not None:
                self._plan_handle.remove()
                self._plan_handle = None
            self._status.content = _markdown(msg.status, msg.state)
            if msg.state is not None and self._play:
                self._sync_inputs(msg.state)
        self.frames_drawn += 1

    def _sync_inputs(self, state: tuple[str, str, str, bool]) -> None:
        """Show what the session applied when it changed (a device button may have changed it); a field the
        page itself just changed already shows its value."""
        if state == self._shown:
            return
        for i, h in enumerate(self._inputs.values()):
            v = state[i]
            if self._shown[i] != v and h.value != v:
                h.value = v
        self._shown = state


def _markdown(status: Status, state: tuple[str, str, str, bool] | None) -> str:
    paused = state is not None and state[3]
    rows = "\n".join(f"| {line.split(': ', 1)[0]} | {line.split(': ', 1)[1]} |" for line in status.lines())
    head = "**AutoOp play**" if state is not None else "**AutoOp teleop**"
    return f"{head}{' (paused)' if paused else ''}\n\n| | |\n|---|---|\n{rows}\n"
