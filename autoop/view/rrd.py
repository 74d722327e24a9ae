"""A :class:`~autoop.view.timeline.Timeline` as a Rerun recording: an ``.rrd`` file, and Rerun's viewer on it.

Entities (world frame z up, metres; Rerun quaternions are x-y-z-w, converted here from the tree's w-x-y-z):

* ``world/capture_volume``: the rectangle on the ground inside which the person is tracked (static);
* ``world/human``, ``world/robot``: the head and root poses per frame (``Transform3D``), with a static
  marker under each (``.../marker``: head ellipsoid or root box, and axes: x red is where it faces);
* ``world/human_path``, ``world/robot_path``: the whole paths on the ground (static line strips);
* ``channels/<channel>``: the 10 command channels per frame (normalized units, ``Scalars``);
* ``tracked``: 1 where the person was tracked, 0 where not, per frame (``Scalars``);
* ``state/mode``, ``state/tracked``: the mode and the tracked flag as state lanes (``StateChange`` at
  each change);
* ``events/mode``, ``events/behavior``, ``events/fall``: mode switches, behavior events, the fall
  (``TextLog``);
* ``video``: the rendered MP4 where there is one (``AssetVideo`` and a ``VideoFrameReference`` per frame);
* ``info``: the recording's details (``TextDocument``, static).

Timelines: ``frame`` (the 50 Hz frame index k) and ``time`` (k / 50 s from the first frame).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from autoop.errors import AutoOpError
from autoop.view.timeline import Timeline
from interface import CHANNEL_NAMES
from interface.timing import DT

#: The application id the recordings carry (Rerun groups recordings by it).
APPLICATION_ID: str = "autoop"
#: Control ticks per frame of an ``autoop eval --video`` MP4 (autoop/video.py: 50 Hz control, 25 fps).
VIDEO_TICKS_PER_FRAME: int = 2


@dataclass(frozen=True)
class RrdOptions:
    """How a timeline is drawn.

    Attributes:
        volume_center, volume_size: the capture volume's rectangle on the ground (m, world frame); the
            default is the scene's (:class:`embodiments.scene.CaptureVolume`).
        video: an MP4 of the same run (``autoop eval --video``), or None. Its frame i was rendered after
            control tick ``2 (i + 1) - 1``, so it is shown at frame ``2 (i + 1)``.
        recording_id: the recording's id (None: Rerun draws one; give one for a reproducible file).
    """

    volume_center: tuple[float, float] | None = None
    volume_size: tuple[float, float] | None = None
    video: Path | None = None
    recording_id: str | None = None


def _volume(opts: RrdOptions) -> tuple[tuple[float, float], tuple[float, float]]:
    if opts.volume_center is not None and opts.volume_size is not None:
        return opts.volume_center, opts.volume_size
    from embodiments.scene import CaptureVolume

    v = CaptureVolume()
    return opts.volume_center or v.center, opts.volume_size or v.size


def _xyzw(pose: np.ndarray) -> np.ndarray:
    """The orientation of ``(T, 7)`` poses ``(x, y, z, qw, qx, qy, qz)`` as Rerun's ``(qx, qy, qz, qw)``."""
    return np.ascontiguousarray(pose[:, [4, 5, 6, 3]], dtype=np.float32)


def _changes(values: list[str]) -> list[int]:
    """The frames where ``values`` changes, the first frame included."""
    return [k for k in range(len(values)) if k == 0 or values[k] != values[k - 1]]


def write_rrd(timeline: Timeline, path: str | Path, options: RrdOptions = RrdOptions()) -> Path:
    """Write ``timeline`` to the ``.rrd`` file ``path`` (parents created, an existing file replaced)."""
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=options.recording_id)
    rec.save(path, default_blueprint=_blueprint(options.video is not None))
    try:
        _log(rec, timeline, options)
        rec.flush()
    finally:
        rec.disconnect()
    return path


def _log(rec, tl: Timeline, opts: RrdOptions) -> None:
    import rerun as rr

    rec.send_recording_name(tl.name)
    n = len(tl)
    frames = np.arange(n)

    def times(k: np.ndarray) -> list:
        k = np.asarray(k, dtype=np.int64)
        return [rr.TimeColumn("frame", sequence=k), rr.TimeColumn("time", duration=k * DT)]

    rec.log("info", rr.TextDocument("```json\n" + json.dumps(dict(tl.info), indent=2, default=str) + "\n```",
                                    media_type="text/markdown"), static=True)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
    (cx, cy), (sx, sy) = _volume(opts)
    hx, hy = 0.5 * sx, 0.5 * sy
    corners = [[cx - hx, cy - hy, 0], [cx + hx, cy - hy, 0], [cx + hx, cy + hy, 0], [cx - hx, cy + hy, 0],
               [cx - hx, cy - hy, 0]]
    rec.log("world/capture_volume", rr.LineStrips3D([corners], colors=[[50, 115, 230]], radii=0.015,
                                                    labels=["capture volume"]), static=True)
    for who, pose, color in (("human", tl.human_pose, [230, 60, 40]), ("robot", tl.robot_pose, [90, 90, 100])):
        rec.send_columns(f"world/{who}", indexes=times(frames),
                         columns=rr.Transform3D.columns(translation=pose[:, :3].astype(np.float32),
                                                        quaternion=_xyzw(pose)))
        ground = np.column_stack([pose[:, 0], pose[:, 1], np.zeros(n)]).astype(np.float32)
        rec.log(f"world/{who}_path", rr.LineStrips3D([ground], colors=[color], radii=0.01), static=True)
    rec.log("world/human/marker", rr.Ellipsoids3D(half_sizes=[[0.1, 0.08, 0.115]], colors=[[235, 200, 170]],
                                                  fill_mode="solid"), static=True)
    rec.log("world/robot/marker", rr.Boxes3D(half_sizes=[[0.2, 0.12, 0.1]], colors=[[90, 90, 100]]), static=True)
    for who in ("human", "robot"):
        rec.log(f"world/{who}/marker", rr.TransformAxes3D(0.3), static=True)

    for i, name in enumerate(CHANNEL_NAMES):
        rec.send_columns(f"channels/{name}", indexes=times(frames), columns=rr.Scalars.columns(scalars=tl.axes[:, i]))
    rec.send_columns("tracked", indexes=times(frames), columns=rr.Scalars.columns(scalars=tl.tracked.astype(np.float64)))

    modes = tl.modes
    tracked = ["tracked" if v else "untracked" for v in tl.tracked]
    for entity, values in (("state/mode", modes), ("state/tracked", tracked)):
        at = _changes(values)
        rec.send_columns(entity, indexes=times(np.array(at)), columns=rr.StateChange.columns(state=[values[k] for k in at]))
    switches = _changes(modes)
    rec.send_columns("events/mode", indexes=times(np.array(switches)),
                     columns=rr.TextLog.columns(text=[f"mode {modes[k]}" for k in switches],
                                                level=["INFO"] * len(switches)))
    if tl.behaviors:
        rec.send_columns("events/behavior", indexes=times(np.array([k for k, _ in tl.behaviors])),
                         columns=rr.TextLog.columns(text=[f"behavior {b}" for _, b in tl.behaviors],
                                                    level=["INFO"] * len(tl.behaviors)))
    if tl.fall_time is not None:
        k = round(tl.fall_time / DT)
        rec.set_time("frame", sequence=k)
        rec.set_time("time", duration=k * DT)
        rec.log("events/fall", rr.TextLog(f"fell at {tl.fall_time:.2f} s", level="WARN"))
    if opts.video is not None:
        _log_video(rec, Path(opts.video))


def _log_video(rec, path: Path) -> None:
    import rerun as rr

    if not path.is_file():
        raise AutoOpError(f"{path}: no such video file")
    asset = rr.AssetVideo(path=path)
    rec.log("video", asset, static=True)
    stamps = np.asarray(asset.read_frame_timestamps_nanos(), dtype=np.int64)
    k = (np.arange(len(stamps)) + 1) * VIDEO_TICKS_PER_FRAME
    rec.send_columns("video", indexes=[rr.TimeColumn("frame", sequence=k), rr.TimeColumn("time", duration=k * DT)],
                     columns=rr.VideoFrameReference.columns_nanos(stamps))


def _blueprint(video: bool):
    import rerun.blueprint as rrb

    side = [rrb.TimeSeriesView(origin="channels", name="channels"),
            rrb.StateTimelineView(origin="state", name="mode and tracked"),
            rrb.TextLogView(origin="events", name="events")]
    if video:
        side.insert(0, rrb.Spatial2DView(origin="video", name="video"))
    return rrb.Blueprint(rrb.Horizontal(rrb.Vertical(rrb.Spatial3DView(origin="world", name="world"),
                                                     rrb.TextDocumentView(origin="info", name="info"),
                                                     row_shares=[4, 1]),
                                        rrb.Vertical(*side), column_shares=[3, 2]),
                         collapse_panels=True)


def check_rrd(path: str | Path) -> int:
    """The number of recordings in the ``.rrd`` file ``path``; an :class:`AutoOpError` if Rerun cannot read
    one there."""
    import rerun.chunk

    try:
        count = len(rerun.chunk.RrdReader(Path(path)).recordings())
    except Exception as e:  # noqa: BLE001  (Rerun's reader raises several error types for a bad file)
        raise AutoOpError(f"{path}: not a readable Rerun recording ({e})") from None
    if count == 0:
        raise AutoOpError(f"{path}: the .rrd file holds no recording")
    return count


def has_display() -> bool:
    """Whether a graphical session is there to show a viewer (``DISPLAY`` or ``WAYLAND_DISPLAY`` set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def open_viewer(path: str | Path) -> subprocess.Popen:
    """Start Rerun's viewer on the ``.rrd`` file ``path`` (detached: it outlives this process)."""
    return subprocess.Popen([sys.executable, "-m", "rerun", str(path)], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
