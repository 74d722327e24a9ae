"""Viewers of a running session behind one small interface, attached through the session's observer hook.

A :class:`Viewer` is called with each tick's :class:`~autoop.teleop.session.TickInfo` (``viewer(info)``, the
observer signature) and closed at the end (``close()``: its threads joined, its window or server gone).
Two are built in (:func:`open_viewer`):

* ``mujoco``: :class:`MujocoViewer`, MuJoCo's own viewer (``mujoco.viewer.launch_passive``) where a display
  exists; it refuses cleanly (:class:`ViewerError`) without one;
* ``browser``: :class:`~autoop.teleop.browser_view.BrowserView`, the same scene in a web page (viser), with
  the status and the session's controls beside it, for a headless machine reached through an SSH tunnel.

:class:`StatusBoard` turns ticks into the status lines every viewer shows: tracked, mode, the behavior
playing, the dead-man, the takeover, the mood, the policy, the robot and the tick time.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np

from autoop.errors import AutoOpError

if TYPE_CHECKING:
    from autoop.teleop.play import PlayControls
    from autoop.teleop.session import TickInfo

#: The viewers :func:`open_viewer` opens (``none``: no viewer).
VIEWERS: tuple[str, ...] = ("browser", "mujoco", "none")


class ViewerError(AutoOpError):
    """A viewer cannot open (no display for MuJoCo's viewer, viser not installed, no port to serve on)."""


@runtime_checkable
class Viewer(Protocol):
    """Draws a session: called with every tick, closed once at the end."""

    def __call__(self, info: TickInfo) -> None:
        """Take this tick (cheap: copy what to draw; drawing happens at the viewer's own pace)."""

    def close(self) -> None:
        """Stop drawing, join the viewer's threads, free its window or server."""


@dataclass(frozen=True)
class Status:
    """What the status panel shows after one tick (strings as shown, units in them)."""

    tracked: str
    mode: str
    behavior: str
    deadman: str
    takeover: str
    mood: str
    policy: str
    robot: str
    tick: str
    time: str

    def lines(self) -> list[str]:
        return [f"tracked: {self.tracked}", f"mode: {self.mode}", f"behavior: {self.behavior}",
                f"dead-man: {self.deadman}", f"takeover: {self.takeover}", f"mood: {self.mood}",
                f"policy: {self.policy}", f"robot: {self.robot}", f"tick: {self.tick}", f"time: {self.time}"]


class StatusBoard:
    """Follows the ticks and says what is going on (:class:`Status`): which behavior is still playing (from
    its firing frame for its catalog duration), and the tick time (the last one, and the p99 of the last
    ``window`` ticks, ms)."""

    def __init__(self, window: int = 500) -> None:
        self._behavior: str | None = None
        self._until = -math.inf
        self._ms: deque[float] = deque(maxlen=window)

    def update(self, info: TickInfo) -> Status:
        from interface.behaviors import behavior

        fired = info.recorded.behavior
        if fired is not None:
            self._behavior, self._until = fired, info.t + behavior(fired).duration
        playing = self._behavior if info.t < self._until else None
        if math.isfinite(info.tick_ms):
            self._ms.append(info.tick_ms)
        if self._ms:
            tick = f"{info.tick_ms:.1f} ms (p99 {np.percentile(np.asarray(self._ms), 99):.1f} ms)"
        else:
            tick = "-"
        tracked = bool(getattr(info.obs, "human_tracked", True))
        if info.policy is not None:
            takeover = "off (play: the policy drives)"
            deadman = "released: robot stands" if info.deadman_released else "held (or off)"
        else:
            takeover = "operator drives" if info.driver == "operator" else "model drives"
            deadman = "released: robot stands" if info.deadman_released else "held"
        return Status(
            tracked="yes" if tracked else "no (outside the capture volume)",
            mode=info.recorded.mode, behavior=playing or "none", deadman=deadman, takeover=takeover,
            mood=info.mood or "-", policy=info.policy or info.driver,
            robot=str(getattr(info.robot, "name", "?")), tick=tick, time=f"{info.t:.2f} s")


class MujocoViewer:
    """MuJoCo's passive viewer on the session's robot, synced at most ``fps`` times a second; the status
    lines are drawn in its corner. A new robot (``autoop play``'s robot switch) reopens the window on it.

    Raises :class:`ViewerError` at construction without a display (``DISPLAY``/``WAYLAND_DISPLAY``)."""

    def __init__(self, fps: float = 60.0, launch: Callable[..., Any] | None = None) -> None:
        from autoop.view.rrd import has_display

        if launch is None and not has_display():
            raise ViewerError("--viewer mujoco needs a display (DISPLAY or WAYLAND_DISPLAY is not set); on a "
                              "headless machine use --viewer browser and an SSH tunnel (docs/play.md)")
        if launch is None:
            import mujoco.viewer

            launch = mujoco.viewer.launch_passive
        self._launch = launch
        self._period = 1.0 / fps
        self._handle: Any = None
        self._model: Any = None
        self._last = -math.inf
        self._board = StatusBoard()

    def __call__(self, info: TickInfo) -> None:
        import time

        status = self._board.update(info)
        model = getattr(info.robot, "model", None)
        if model is None:
            return
        if model is not self._model:
            self.close()
            self._handle = self._launch(model, info.robot.data, show_left_ui=False, show_right_ui=False)
            self._model = model
        now = time.perf_counter()
        if now - self._last < self._period:
            return
        self._last = now
        if hasattr(self._handle, "is_running") and not self._handle.is_running():
            raise KeyboardInterrupt("the MuJoCo viewer was closed")
        if hasattr(self._handle, "set_texts"):
            lines = status.lines()
            self._handle.set_texts([(None, None, "\n".join(s.split(": ")[0] for s in lines),
                                     "\n".join(s.split(": ", 1)[1] for s in lines))])
        self._handle.sync()

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
        self._handle = None
        self._model = None


def open_viewer(kind: str, *, controls: PlayControls | None = None, port: int = 8080, host: str = "127.0.0.1",
                fps: float = 25.0, announce: Callable[[str], None] = print) -> Viewer | None:
    """The viewer ``kind`` (:data:`VIEWERS`; ``none``: None). ``controls``: what the browser view's controls
    change (None: it only shows). ``announce`` gets the browser view's URL and SSH tunnel line."""
    if kind == "none":
        return None
    if kind == "mujoco":
        return MujocoViewer()
    if kind == "browser":
        from autoop.teleop.browser_view import BrowserView

        view = BrowserView(controls=controls, port=port, host=host, fps=fps)
        for line in view.instructions():
            announce(line)
        return view
    raise ViewerError(f"unknown viewer {kind!r}; known: {', '.join(VIEWERS)}")


@contextmanager
def viewing(kind: str, **options: Any) -> Iterator[list[Viewer]]:
    """The observers a session runs with: the viewer ``kind`` (:func:`open_viewer` with ``options``) in a
    list, empty for ``none``; the viewer is closed when the block ends, however it ends."""
    viewer = open_viewer(kind, **options)
    try:
        yield [viewer] if viewer is not None else []
    finally:
        if viewer is not None:
            viewer.close()
