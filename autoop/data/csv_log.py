"""Import of a plain CSV log (a real operator session) onto the exact 50 Hz grid.

Columns (header row required, order free, see ``docs/recording-format.md``):

* ``time``: seconds on the session clock, strictly increasing, any (irregular) rate;
* ``human_x, human_y, human_z, human_qw, human_qx, human_qy, human_qz``: world head (hat) pose,
  metres and a unit quaternion (w, x, y, z); cells may be empty only on rows with ``human_tracked = 0``;
* ``robot_x ... robot_qz``: world root pose of the robot, same layout;
* one column per interface channel, named as the channel (``walk.vx`` ... ``gait.energy``), normalized;
* ``mode``: ``walk`` or ``stand``;
* optional ``behavior``: a behavior name on the row where its button was pressed, else empty or ``none``;
* optional ``human_tracked``: 1 or 0 (default 1);
* optional ``mood``: the session's mood, the same on every row (else given to the importer).

Resampling onto ``t0 + k / 50``: positions and channels are interpolated linearly, quaternions by
slerp (scipy), the mode is held from the last sample at or before the frame, a behavior event goes to
the nearest frame (to the next free one if two land on the same frame, which the report counts), and a
frame is tracked only if both samples around it are. The episode clock starts at 0 on the first row; the
log's time of that row is kept as ``meta.extra["time_origin"]``. Any bad cell (NaN, inf, unparseable, out of range,
a position beyond ``POSITION_LIMIT_M``, non-unit quaternion, unknown name) fails with the file, line and column
named.

Human-only tracks (``human_only``, ``autoop data import --human-only``: a person's motion from elsewhere,
no operator): only ``time``, the ``human_*`` pose columns and the optional ``human_tracked`` and ``mood``
are read; a robot, channel, mode or behavior column is refused (it would be ignored). The episode's robot
pose column holds the start pose of :func:`autoop.data.human_only.robot_start_pose` on every frame, its
commands are neutral channels in mode ``stand`` with no behavior, and ``meta.extra["human_only"]`` is True:
training leaves it out, evaluation replays it (:mod:`autoop.data.human_only`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from autoop.data.episode import POSITION_LIMIT_M, SPLITS, Episode, EpisodeMeta, frames_in, grid_times
from autoop.data.human_only import robot_start_pose
from autoop.digest import file_sha256
from autoop.errors import AutoOpError, CsvImportError
from interface import (
    BEHAVIOR_NAMES,
    CHANNEL_NAMES,
    CHANNELS,
    MODES,
    MOODS,
    NEUTRAL,
    CommandBatch,
    behavior,
    canonical_quat,
)
from interface.poses import POSE_FIELDS, QUAT_NORM_TOL
from interface.timing import CONTROL_HZ

POSE_COLUMNS: dict[str, tuple[str, ...]] = {
    body: tuple(f"{body}_{f}" for f in POSE_FIELDS) for body in ("human", "robot")
}
REQUIRED_COLUMNS: tuple[str, ...] = ("time", *POSE_COLUMNS["human"], *POSE_COLUMNS["robot"], *CHANNEL_NAMES, "mode")
OPTIONAL_COLUMNS: tuple[str, ...] = ("behavior", "human_tracked", "mood")
#: Columns of a human-only track (``human_only``): required, then optional.
HUMAN_ONLY_REQUIRED: tuple[str, ...] = ("time", *POSE_COLUMNS["human"])
HUMAN_ONLY_OPTIONAL: tuple[str, ...] = ("human_tracked", "mood")


@dataclass(frozen=True)
class CsvImportOptions:
    """Settings of a CSV import.

    Attributes:
        mood: the session mood when the file has no ``mood`` column.
        embodiment, operator, participant: metadata recorded with the episode.
        clamp: clamp out-of-range channel values (and count them) instead of failing.
        max_gap: largest allowed time between two rows, in seconds.
        quat_tol: allowed ``| |q| - 1 |`` before a quaternion counts as corrupt.
        human_only: the file is a human-only track (see the module docstring).
        split: ``"train"`` or ``"test"``, stored as ``meta.extra["split"]``; None stores none (an episode
            without a split counts as train for training and evaluation).
    """

    mood: str | None = None
    embodiment: str = "unknown"
    operator: str = "unknown"
    participant: str = "unknown"
    clamp: bool = False
    max_gap: float = 0.5
    quat_tol: float = QUAT_NORM_TOL
    human_only: bool = False
    split: str | None = None

    def __post_init__(self) -> None:
        if self.split is not None and self.split not in SPLITS:
            raise AutoOpError(f"split: expected one of {', '.join(SPLITS)}, got {self.split!r}")
        # a NaN would turn the check off (every comparison with it is False; issue 21)
        if not (math.isfinite(self.max_gap) and self.max_gap > 0):
            raise AutoOpError(f"max_gap: expected a finite number > 0 (seconds), got {self.max_gap!r}")


@dataclass
class CsvImportReport:
    """What an import did, for the user to read."""

    file: str
    rows: int
    frames: int
    source_rate_hz: float
    duration_s: float
    clamped: dict[str, int] = field(default_factory=dict)
    behavior_events: int = 0
    behavior_events_shifted: int = 0
    untracked_frames: int = 0
    largest_gap_s: float = 0.0
    sha256: str = ""
    human_only: bool = False
    split: str | None = None
    start_pose: dict[str, Any] | None = None

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _parse_float(path: Path, text: str, line: int, column: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise CsvImportError(path, f"value {text!r} is not a number", line, column) from None
    if not math.isfinite(value):
        raise CsvImportError(path, f"value {text!r} is not a finite number", line, column)
    return value


def read_csv_log(path: str | Path, options: CsvImportOptions | None = None) -> tuple[Episode, CsvImportReport]:
    """Read and resample one CSV log; returns the episode and an import report. The episode's
    ``meta.extra["source_sha256"]`` is the content hash of the file (``sha256:<hex>``)."""
    opts = options or CsvImportOptions()
    path = Path(path)
    try:
        handle = open(path, newline="", encoding="utf-8")  # noqa: SIM115 - the `with` below; open's OSError reported alone
        digest = "sha256:" + file_sha256(path)
    except OSError as e:
        raise CsvImportError(path, f"cannot open ({e.strerror})") from None
    with handle:
        reader = csv.reader(handle)
        try:
            header = [h.strip() for h in next(reader)]
        except StopIteration:
            raise CsvImportError(path, "empty file (no header row)") from None
        except csv.Error as e:
            raise CsvImportError(path, f"not a CSV file ({e})", 1) from None
        col = _check_header(path, header, opts.human_only)
        rows: list[tuple[int, list[str]]] = []
        try:
            for fields in reader:
                if not fields or all(not f.strip() for f in fields):
                    continue
                rows.append((reader.line_num, [f.strip() for f in fields]))
        except csv.Error as e:
            raise CsvImportError(path, f"malformed CSV ({e})", reader.line_num) from None
    if len(rows) < 2:
        raise CsvImportError(path, f"needs at least 2 data rows to resample, found {len(rows)}")

    n = len(rows)
    lines = np.array([ln for ln, _ in rows])
    t = np.empty(n)
    human = np.empty((n, 7))
    robot = np.empty((n, 7))
    axes = np.empty((n, len(CHANNEL_NAMES)))
    mode = np.empty(n, dtype=np.int8)
    tracked = np.ones(n, dtype=bool)
    events: list[tuple[int, int, float]] = []  # (row, behavior id, time)
    moods: set[str] = set()
    clamped: dict[str, int] = {}
    width = len(header)

    for r, (line, fields) in enumerate(rows):
        if len(fields) != width:
            raise CsvImportError(path, f"row has {len(fields)} fields, header has {width}", line)
        t[r] = _parse_float(path, fields[col["time"]], line, "time")
        if r and t[r] <= t[r - 1]:
            raise CsvImportError(path, f"time {float(t[r])!r} is not after the previous row's {float(t[r - 1])!r} "
                                       "(time must increase strictly)", line, "time")
        if "human_tracked" in col:
            flag = fields[col["human_tracked"]]
            if flag not in ("0", "1"):
                raise CsvImportError(path, f"value {flag!r} is not 0 or 1", line, "human_tracked")
            tracked[r] = flag == "1"
        for body, out in (("human", human), ("robot", robot))[: 1 if opts.human_only else 2]:
            names = POSE_COLUMNS[body]
            cells = [fields[col[c]] for c in names]
            if body == "human" and not tracked[r] and all(c == "" for c in cells):
                out[r] = np.nan  # filled from the nearest tracked sample below
                continue
            for k, c in enumerate(names):
                out[r, k] = _parse_float(path, cells[k], line, c)
                if k < 3 and abs(out[r, k]) > POSITION_LIMIT_M:
                    raise CsvImportError(path, f"value {cells[k]} m is outside the plausible range "
                                               f"[-{POSITION_LIMIT_M:g}, {POSITION_LIMIT_M:g}] m of a position in "
                                               "the capture volume (metres expected; a unit or mocap error?)",
                                         line, c)
            q = out[r, 3:]
            norm = float(np.linalg.norm(q))
            if abs(norm - 1.0) > opts.quat_tol:
                raise CsvImportError(path, f"quaternion ({', '.join(f'{v:g}' for v in q)}) has norm {norm:.6g}, "
                                           f"not 1 within {opts.quat_tol:g}", line, f"{body}_qw..{body}_qz")
            out[r, 3:] = q / norm
        if "mood" in col:
            moods.add(fields[col["mood"]])
        if opts.human_only:
            continue
        for k, ch in enumerate(CHANNELS):
            v = _parse_float(path, fields[col[ch.name]], line, ch.name)
            if not ch.low <= v <= ch.high:
                if not opts.clamp:
                    raise CsvImportError(path, f"value {v:g} outside the {ch.kind} range [{ch.low:g}, {ch.high:g}] "
                                               "(use clamping to bring it in range and count it)", line, ch.name)
                v = min(max(v, ch.low), ch.high)
                clamped[ch.name] = clamped.get(ch.name, 0) + 1
            axes[r, k] = v
        m = fields[col["mode"]]
        if m not in MODES:
            raise CsvImportError(path, f"unknown mode {m!r}; known: {', '.join(MODES)}", line, "mode")
        mode[r] = MODES.index(m)
        if "behavior" in col:
            b = fields[col["behavior"]]
            if b not in ("", "none"):
                if b not in BEHAVIOR_NAMES:
                    raise CsvImportError(path, f"unknown behavior {b!r}; known: {', '.join(BEHAVIOR_NAMES[1:])}",
                                         line, "behavior")
                if m not in behavior(b).modes:
                    raise CsvImportError(path, f"behavior {b!r} may only start in mode(s) "
                                               f"{', '.join(behavior(b).modes)}, row is in {m!r}", line, "behavior")
                events.append((r, BEHAVIOR_NAMES.index(b), t[r]))

    mood = _session_mood(path, moods, opts)
    gaps = np.diff(t)
    largest_gap = float(gaps.max())
    if largest_gap > opts.max_gap:
        r = int(np.argmax(gaps)) + 1
        raise CsvImportError(path, f"gap of {largest_gap:.3f} s before this row exceeds max_gap {opts.max_gap:g} s",
                             int(lines[r]), "time")
    if not tracked.any():
        raise CsvImportError(path, "the human is never tracked (human_tracked is 0 on every row)")
    _fill_untracked(human, tracked)

    # The episode clock starts at the first row (LeRobot reads float64 columns back as float32, which keeps
    # sub-millisecond times only near zero); the log's own start time is kept in meta.extra.
    origin = float(t[0])
    t = t - origin
    grid = grid_times(0.0, frames_in(t[-1]))
    res_human = _resample_poses(t, human, grid)
    held = np.clip(np.searchsorted(t, grid + 1e-9, side="right") - 1, 0, n - 1)
    hi = np.clip(np.searchsorted(t, grid - 1e-9, side="left"), 0, n - 1)
    res_tracked = tracked[held] & tracked[hi]
    if opts.human_only:
        return _human_only_episode(path, opts, grid, res_human, res_tracked, n, origin, digest, mood, largest_gap, t)
    res_robot = _resample_poses(t, robot, grid)
    res_axes = np.stack([np.interp(grid, t, axes[:, k]) for k in range(axes.shape[1])], axis=-1)
    res_mode = mode[held]

    res_beh = np.zeros(len(grid), dtype=np.int16)
    shifted = 0
    for r, bid, tr in events:
        k = int(round((tr - origin) * CONTROL_HZ))
        k0 = k
        while k < len(grid) and res_beh[k] != 0:
            k += 1
        if k >= len(grid):
            raise CsvImportError(path, "behavior event falls after the last frame after shifting off an occupied "
                                       "frame", int(lines[r]), "behavior")
        if MODES[res_mode[k]] not in behavior(BEHAVIOR_NAMES[bid]).modes:
            raise CsvImportError(path, f"behavior {BEHAVIOR_NAMES[bid]!r} lands on frame {k}, which is in mode "
                                       f"{MODES[res_mode[k]]!r} after resampling", int(lines[r]), "behavior")
        shifted += k != k0
        res_beh[k] = bid

    meta = EpisodeMeta(mood=mood, embodiment=opts.embodiment, operator=opts.operator,
                       participant=opts.participant, source=f"csv:{path.name}",
                       extra={"csv_rows": n, "time_origin": origin, "clamped": clamped, "behavior_events_shifted": shifted,
                              "source_sha256": digest, **_split_extra(opts)})
    episode = Episode(meta, res_human, res_robot, res_tracked,
                      CommandBatch(grid, res_axes.astype(np.float32), res_mode, res_beh))
    report = CsvImportReport(
        file=str(path), rows=n, frames=len(grid), source_rate_hz=float((n - 1) / (t[-1] - t[0])),
        duration_s=float(t[-1] - t[0]), clamped=clamped, behavior_events=len(events),
        behavior_events_shifted=shifted, untracked_frames=int((~res_tracked).sum()), largest_gap_s=largest_gap,
        sha256=digest, split=opts.split,
    )
    return episode, report


def _split_extra(opts: CsvImportOptions) -> dict[str, str]:
    """``{"split": ...}`` for ``meta.extra`` when the import sets one, else nothing."""
    return {} if opts.split is None else {"split": opts.split}


def _human_only_episode(path: Path, opts: CsvImportOptions, grid: np.ndarray, human: np.ndarray,
                        tracked: np.ndarray, rows: int, origin: float, digest: str, mood: str, largest_gap: float,
                        t: np.ndarray) -> tuple[Episode, CsvImportReport]:
    """The episode of a human-only track (resampled head poses ``human`` and ``tracked`` on ``grid``): the
    robot's start pose (:func:`robot_start_pose`) on every frame, neutral channels, mode stand, no behavior."""
    start = robot_start_pose(human, tracked)
    n = len(grid)
    commands = CommandBatch(grid, np.tile(NEUTRAL, (n, 1)).astype(np.float32),
                            np.full(n, MODES.index("stand"), dtype=np.int8), np.zeros(n, dtype=np.int16))
    meta = EpisodeMeta(mood=mood, embodiment=opts.embodiment, operator="none", participant=opts.participant,
                       source=f"csv:{path.name}",
                       extra={"csv_rows": rows, "time_origin": origin, "source_sha256": digest, "human_only": True,
                              "start_pose": start.to_dict(), **_split_extra(opts)})
    episode = Episode(meta, human, np.tile(start.pose, (n, 1)), tracked, commands)
    report = CsvImportReport(
        file=str(path), rows=rows, frames=n, source_rate_hz=float((rows - 1) / (t[-1] - t[0])),
        duration_s=float(t[-1] - t[0]), untracked_frames=int((~tracked).sum()), largest_gap_s=largest_gap,
        sha256=digest, human_only=True, split=opts.split, start_pose=start.to_dict(),
    )
    return episode, report


def _check_header(path: Path, header: list[str], human_only: bool = False) -> dict[str, int]:
    seen: dict[str, int] = {}
    for i, h in enumerate(header):
        if h in seen:
            raise CsvImportError(path, f"column {h!r} appears twice in the header", 1, h)
        seen[h] = i
    if human_only:
        return _check_human_only_header(path, header, seen)
    missing = [c for c in REQUIRED_COLUMNS if c not in seen]
    unknown = [h for h in header if h not in REQUIRED_COLUMNS and h not in OPTIONAL_COLUMNS]
    problems = []
    if missing:
        problems.append(f"missing required column(s): {', '.join(missing)}")
    if unknown:
        problems.append(f"unknown column(s) {', '.join(map(repr, unknown))}")
    if problems:
        raise CsvImportError(path, "; ".join(problems) + " (the columns are listed in docs/recording-format.md)",
                             1, (missing or unknown)[0])
    return seen


def _check_human_only_header(path: Path, header: list[str], seen: dict[str, int]) -> dict[str, int]:
    """The columns of a human-only track: an operator-log column (robot pose, channel, mode, behavior) is
    refused, not ignored, so that a full log given ``--human-only`` by mistake does not lose its operator."""
    missing = [c for c in HUMAN_ONLY_REQUIRED if c not in seen]
    if missing:
        raise CsvImportError(path, f"missing required column(s) of a human-only track: {', '.join(missing)} "
                                   "(time, the human_* head pose, optional human_tracked and mood; "
                                   "docs/recording-format.md)", 1, missing[0])
    operator = [h for h in header if h in REQUIRED_COLUMNS + OPTIONAL_COLUMNS and h not in HUMAN_ONLY_REQUIRED
                and h not in HUMAN_ONLY_OPTIONAL]
    if operator:
        raise CsvImportError(path, f"column(s) {', '.join(map(repr, operator))} of an operator log in a human-only "
                                   "import (--human-only reads only time, the human_* head pose, human_tracked and "
                                   "mood): drop them, or import the file as an operator log without --human-only",
                             1, operator[0])
    unknown = [h for h in header if h not in HUMAN_ONLY_REQUIRED and h not in HUMAN_ONLY_OPTIONAL]
    if unknown:
        raise CsvImportError(path, f"unknown column(s) {', '.join(map(repr, unknown))} (the columns of a human-only "
                                   "track are listed in docs/recording-format.md)", 1, unknown[0])
    return seen


def _session_mood(path: Path, moods: set[str], opts: CsvImportOptions) -> str:
    if len(moods) > 1:
        raise CsvImportError(path, f"the mood column changes within the file ({', '.join(sorted(moods))}); "
                                   "one file is one session of one mood", column="mood")
    mood = next(iter(moods)) if moods else (opts.mood or "default")
    if opts.mood is not None and moods and opts.mood != mood:
        raise CsvImportError(path, f"the file says mood {mood!r} but {opts.mood!r} was asked for", column="mood")
    if mood not in MOODS:
        raise CsvImportError(path, f"unknown mood {mood!r}; known: {', '.join(MOODS)}", column="mood")
    return mood


def _fill_untracked(human: np.ndarray, tracked: np.ndarray) -> None:
    """Give untracked rows with empty cells the nearest earlier tracked pose (or the first one)."""
    empty = np.isnan(human[:, 0])
    if not empty.any():
        return
    idx = np.where(~empty, np.arange(len(human)), -1)
    last = np.maximum.accumulate(idx)
    first = int(np.argmax(~empty))
    last[last < 0] = first
    human[empty] = human[last[empty]]


def _resample_poses(t: np.ndarray, poses: np.ndarray, grid: np.ndarray) -> np.ndarray:
    out = np.empty((len(grid), 7))
    for k in range(3):
        out[:, k] = np.interp(grid, t, poses[:, k])
    rots = Rotation.from_quat(poses[:, 3:], scalar_first=True)
    out[:, 3:] = canonical_quat(Slerp(t, rots)(np.clip(grid, t[0], t[-1])).as_quat(scalar_first=True))
    return out


def write_csv_log(
    path: str | Path,
    t: np.ndarray,
    human_pose: np.ndarray,
    robot_pose: np.ndarray,
    axes: np.ndarray,
    modes: np.ndarray,
    behaviors: np.ndarray | None = None,
    human_tracked: np.ndarray | None = None,
    mood: str | None = None,
) -> None:
    """Write samples in the documented CSV layout (the inverse of :func:`read_csv_log` before resampling).

    ``modes`` and ``behaviors`` are integer codes (mode index, behavior id with 0 = none).
    """
    n = len(t)
    header = list(REQUIRED_COLUMNS) + ["behavior", "human_tracked"] + (["mood"] if mood else [])
    from autoop.atomic import atomic_path

    with atomic_path(path) as tmp, open(tmp, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f)
        w.writerow(header)
        for r in range(n):
            row = [repr(float(t[r]))]
            row += [repr(float(v)) for v in human_pose[r]]
            row += [repr(float(v)) for v in robot_pose[r]]
            row += [repr(float(v)) for v in axes[r]]
            row.append(MODES[int(modes[r])])
            row.append("" if behaviors is None or behaviors[r] == 0 else BEHAVIOR_NAMES[int(behaviors[r])])
            row.append("1" if human_tracked is None or human_tracked[r] else "0")
            if mood:
                row.append(mood)
            w.writerow(row)


def episode_to_csv(episode: Episode, path: str | Path) -> None:
    """Export an episode in the documented CSV layout (on its 50 Hz grid)."""
    c = episode.commands
    write_csv_log(path, c.t, episode.human_pose, episode.robot_pose, c.axes, c.mode, c.behavior,
                  episode.human_tracked, episode.meta.mood)
