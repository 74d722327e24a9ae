"""MP4 recording of a MuJoCo embodiment through its offscreen renderer (imageio + imageio-ffmpeg)."""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from autoop.errors import AutoOpError

if TYPE_CHECKING:  # the embodiments package loads MuJoCo: imported where a robot is made
    from embodiments.contract import Embodiment

#: Control ticks per video frame: 50 Hz control, 25 fps video.
TICKS_PER_FRAME: int = 2


def video_writer(path: Path, robot: Embodiment, width: int = 640, height: int = 480
                 ) -> tuple[Any, Callable[[Embodiment], None]]:
    """Open an MP4 at ``path`` and return ``(writer, on_tick)``; call ``on_tick(robot)`` after every control
    tick and ``writer.close()`` at the end. Fails with a clear error when offscreen rendering does not work."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import imageio.v2 as imageio
    except ImportError as e:  # pragma: no cover - a declared dependency
        raise AutoOpError(f"video needs imageio and imageio-ffmpeg ({e})") from None
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        robot.render(width, height)
    except Exception as e:  # noqa: BLE001  (GL back ends fail with many error types)
        raise AutoOpError(f"offscreen rendering failed ({e}); set MUJOCO_GL=egl or MUJOCO_GL=osmesa") from None
    writer = imageio.get_writer(str(path), fps=50 // TICKS_PER_FRAME, codec="libx264", quality=7, macro_block_size=16)
    count = [0]

    def on_tick(r: Embodiment) -> None:
        count[0] += 1
        if count[0] % TICKS_PER_FRAME == 0:
            writer.append_data(r.render(width, height))

    return writer, on_tick


def record_rollout(path: Path, embodiment: str, episode: Any, policy: Any, seconds: float | None = None,
                   size: tuple[int, int] = (640, 480), seed: int = 0) -> Any:
    """Run :func:`autoop.eval.rollout` of ``policy`` on ``episode`` with a new ``embodiment`` and write it
    to the MP4 ``path``; returns the rollout. Set ``MUJOCO_GL`` before mujoco is first imported."""
    import embodiments
    from autoop.eval.rollout import rollout

    robot = embodiments.make(embodiment)
    try:
        robot.reset(seed)
        writer, on_tick = video_writer(Path(path), robot, *size)
        try:
            return rollout(robot, episode, policy, seed, seconds, on_tick=on_tick)
        finally:
            writer.close()
    finally:
        robot.close()


@dataclass(frozen=True)
class VideoJob:
    """One MP4: ``policy`` (a checkpoint directory, or ``"scripted"``) on ``embodiment`` replaying episode
    ``episode`` of the dataset ``data`` with seed 0, for ``seconds`` (None: the whole episode)."""

    data: str
    episode: int
    policy: str
    embodiment: str
    seconds: float | None
    size: tuple[int, int]
    path: str
    runtime: Any = None  # an autoop.runtime.RuntimeConfig for a checkpoint (None: the defaults)


def render_video(job: VideoJob) -> str | None:
    """Render ``job`` in this process; None, or why it failed. Offscreen GL works only if mujoco was not
    imported before in this process (its GL back end is chosen at import): :func:`render_videos` runs it
    in fresh processes."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from autoop.data.store import Dataset
    from autoop.eval.evaluate import SCRIPTED
    from autoop.eval.rollout import ModelPolicy, ScriptedPolicy

    episode = Dataset.open(job.data).episode(job.episode)
    if job.policy == SCRIPTED:
        policy: Any = ScriptedPolicy()
    else:
        from autoop.model import load_checkpoint

        policy = ModelPolicy(load_checkpoint(job.policy)[0], job.runtime)
    try:
        record_rollout(Path(job.path), job.embodiment, episode, policy, job.seconds, job.size)
    except AutoOpError as e:  # no offscreen GL here: say so, let the caller decide
        return str(e)
    return None


def render_videos(jobs: Sequence[VideoJob], workers: int = 1) -> list[str | None]:
    """:func:`render_video` of each job in spawned processes (``workers`` at a time), so the GL back end is
    chosen there whatever this process imported; per job None or why it failed."""
    import multiprocessing as mp

    if not jobs:
        return []
    with mp.get_context("spawn").Pool(max(1, min(workers, len(jobs)))) as pool:
        return pool.map(render_video, list(jobs))
