"""Walking pattern: footstep planning from a velocity command, step timing, swing-foot trajectories and
the ZMP reference over the preview horizon.

Ground-plane poses are ``(x, y, yaw)`` of a foot's ankle point projected to the ground, world frame.
A step is a double-support phase (the ZMP moves from the previous stance foot to the new one) followed by
a single-support phase (the other foot swings to its planned landing). Lateral and turning motion is taken
on the steps of the *leading* foot (left foot when moving or turning left) so that the feet never cross;
the other foot then closes to the nominal spacing.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

Side = Literal["left", "right"]
OTHER: dict[str, str] = {"left": "right", "right": "left"}
SIGN: dict[str, float] = {"left": 1.0, "right": -1.0}


@dataclass(frozen=True)
class GaitConfig:
    """Gait settings (SI units).

    Attributes:
        step_time_calm / step_time_energetic: step period at gait.energy 0 and 1 (s).
        min_step_time / min_step_time_energetic: shortest step the planner may choose to reach a commanded
            speed, at gait.energy 0 and 1 (s; linear in between).
        step_time_hysteresis: a new step keeps the last one's period unless they differ by more than this (s).
        double_support: fraction of a step with both feet down.
        spacing: lateral distance between the feet's ankle points (m).
        max_forward, max_backward, max_lateral, max_turn: per-step limits (m, m, m, rad); lateral and turn
            limits apply to the leading foot's step.
        max_forward_energetic: the forward limit at gait.energy 1 (m; linear from ``max_forward`` at 0):
            more energy, longer and quicker steps, a higher top speed.
        max_accel: largest change of the stepping velocity (m/s, m/s, rad/s) from one step to the next;
            the planner ramps toward a new command at this rate.
        limit_norm: a step mixing forward, lateral and turning motion is scaled into the unit ball of this
            p-norm of the per-axis fractions (2: ellipsoid; 1: diamond, more cautious for mixed commands).
        swing_height_calm / swing_height_energetic: peak foot lift (m).
        zmp_inset: ZMP target this far from the sole centre toward the other foot (m).
        zmp_forward: ZMP target this far ahead of the ankle (m).
        start_time, stop_time: double-support time to shift the ZMP when starting and after stopping (s).
        start_delay: time the ZMP stays where it is after a start before it shifts (s). The preview controller
            sees the shift this much earlier; a tall robot (slow pendulum) needs it: with none, G1's CoM
            jerked toward the first stance foot and overshot it.
    """

    step_time_calm: float = 0.36
    step_time_energetic: float = 0.33
    min_step_time: float = 0.33
    min_step_time_energetic: float = 0.32
    step_time_hysteresis: float = 0.02
    double_support: float = 0.2
    spacing: float = 0.13
    max_forward: float = 0.15
    max_forward_energetic: float = 0.17
    max_backward: float = 0.10
    max_lateral: float = 0.08
    max_turn: float = 0.5
    max_accel: tuple[float, float, float] = (0.1, 0.06, 0.35)  # per-step change of (vx, vy, yaw_rate)
    limit_norm: float = 1.0  # p of the p-norm that combines the per-step limits (2: ellipsoid, 1: diamond)
    swing_height_calm: float = 0.05
    swing_height_energetic: float = 0.055
    zmp_inset: float = 0.012
    zmp_forward: float = 0.01
    start_time: float = 0.35
    stop_time: float = 0.5
    start_delay: float = 0.0


def swing_height(cfg: GaitConfig, energy: float) -> float:
    """Peak foot lift (m) of a step at gait ``energy`` (0..1): linear from calm to energetic."""
    return cfg.swing_height_calm + energy * (cfg.swing_height_energetic - cfg.swing_height_calm)


def se2_compose(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pose ``b`` (expressed in frame ``a``) in the world: a (+) b."""
    c, s = math.cos(a[2]), math.sin(a[2])
    return np.array([a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2]])


def wrap(a: float) -> float:
    return float((a + np.pi) % (2 * np.pi) - np.pi)


@dataclass(frozen=True)
class StepCommand:
    """Velocity command the planner works from: m/s, m/s, rad/s, and gait energy in [0, 1]."""

    vx: float = 0.0
    vy: float = 0.0
    yaw_rate: float = 0.0
    energy: float = 0.0


@dataclass
class FootTargets:
    """Where the feet and the ZMP should be now. Foot poses are ankle points: (x, y, z, yaw) per side."""

    left: np.ndarray
    right: np.ndarray
    zmp: np.ndarray
    support: str  # "double", "left" or "right" (the stance foot in single support)
    phase: float  # progress of the swing in [0, 1] (0 in double support)


@dataclass
class _Step:
    stance: str
    duration: float
    swing_from: np.ndarray
    swing_to: np.ndarray
    height: float
    nominal_to: np.ndarray | None = None  # the landing as planned, before balance adjustments

    def __post_init__(self) -> None:
        if self.nominal_to is None:
            self.nominal_to = self.swing_to.copy()


class GaitPlanner:
    """Footsteps, timing, swing trajectories and the ZMP reference. Call :meth:`update` every ``dt``."""

    def __init__(self, config: GaitConfig, dt: float, horizon: int) -> None:
        self.cfg = config
        self.dt = dt
        self.horizon = horizon
        self.reset(np.zeros(3))

    # ------------------------------------------------------------------ state
    def reset(self, center: np.ndarray) -> None:
        """Stand with the feet parallel about ``center`` (x, y, yaw)."""
        half = 0.5 * self.cfg.spacing
        self.feet = {s: se2_compose(center, np.array([0.0, SIGN[s] * half, 0.0])) for s in ("left", "right")}
        self.walking = False
        self.stop_requested = False
        self.step: _Step | None = None
        self.t_step = 0.0
        self._zmp_from = self.midpoint_zmp()  # ZMP at the start of the current transition
        self._transition = 0.0  # remaining time of a stand <-> walk ZMP shift
        self._transition_total = 0.0
        self._stand_zmp = self.midpoint_zmp()
        self.command = StepCommand()
        self._requested = StepCommand()
        self._gait_cmd = StepCommand()  # the ramped command the current step was planned with
        self._clock = 0.0  # seconds since reset
        self._version = 0  # bumped whenever the plan changes; keys the cache of ZMP segments
        self._cache: tuple[int, float, np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None = None
        self.steps_taken = 0
        self._preview = np.tile(self._stand_zmp, (self.horizon + 1, 1))

    def midpoint_zmp(self) -> np.ndarray:
        return 0.5 * (self._sole_zmp("left", self.feet["left"], inset=False)
                      + self._sole_zmp("right", self.feet["right"], inset=False))

    def _sole_zmp(self, side: str, foot: np.ndarray, inset: bool = True) -> np.ndarray:
        off = np.array([self.cfg.zmp_forward, -SIGN[side] * self.cfg.zmp_inset if inset else 0.0, 0.0])
        return se2_compose(foot, off)[:2]

    # ------------------------------------------------------------------ planning
    def step_time(self, cmd: StepCommand, previous: float | None = None) -> float:
        """Step period (whole ticks) for ``cmd``; within ``step_time_hysteresis`` of ``previous`` the previous
        period is kept, so a noisy command does not make the rhythm jitter by a tick every step."""
        t = self._raw_step_time(cmd)
        if previous is not None and abs(t - previous) <= self.cfg.step_time_hysteresis + 1e-9:
            return previous
        return t

    def max_forward(self, energy: float) -> float:
        """Forward per-step limit at gait energy ``energy`` (m)."""
        c = self.cfg
        return c.max_forward + energy * (c.max_forward_energetic - c.max_forward)

    def _raw_step_time(self, cmd: StepCommand) -> float:
        c = self.cfg
        t = c.step_time_calm + cmd.energy * (c.step_time_energetic - c.step_time_calm)
        limit = self.max_forward(cmd.energy) if cmd.vx >= 0 else c.max_backward
        if abs(cmd.vx) > 1e-6:
            t = min(t, 0.95 * limit / abs(cmd.vx))
        if abs(cmd.vy) > 1e-6:  # the leading foot takes twice the per-step share
            t = min(t, 0.95 * c.max_lateral / (2.0 * abs(cmd.vy)))
        if abs(cmd.yaw_rate) > 1e-6:
            t = min(t, 0.95 * c.max_turn / (2.0 * abs(cmd.yaw_rate)))
        t = max(t, c.min_step_time + cmd.energy * (c.min_step_time_energetic - c.min_step_time))
        # a whole number of ticks, so that steps land exactly when the previewed reference says they do
        return float(max(1, np.floor(t / self.dt + 1e-9)) * self.dt)

    def plan_landing(self, stance_side: str, stance: np.ndarray, cmd: StepCommand, duration: float,
                     square_up: bool = False) -> np.ndarray:
        """Landing pose of the swing foot (the side opposite ``stance_side``)."""
        swing = OTHER[stance_side]
        sign = SIGN[swing]
        if square_up:
            return se2_compose(stance, np.array([0.0, sign * self.cfg.spacing, 0.0]))
        c = self.cfg
        dx = cmd.vx * duration
        leading_lat = (cmd.vy > 0) == (swing == "left")
        leading_turn = (cmd.yaw_rate > 0) == (swing == "left")
        dy = 2.0 * cmd.vy * duration if leading_lat else 0.0
        dth = 2.0 * cmd.yaw_rate * duration if leading_turn else 0.0
        # scale into the per-step ellipsoid; the longer steps of high energy only for straight walking: the
        # extra length shrinks as the command turns or strafes (sustained fastest turn with the long steps fell)
        mixed = min(1.0, 2.0 * duration * (abs(cmd.yaw_rate) / c.max_turn + abs(cmd.vy) / c.max_lateral))
        fx = c.max_forward + (1.0 - mixed) * (self.max_forward(cmd.energy) - c.max_forward) if dx >= 0 \
            else c.max_backward
        p = c.limit_norm
        e = abs(dx / fx) ** p + abs(dy / c.max_lateral) ** p + abs(dth / c.max_turn) ** p
        if e > 1.0:
            k = e ** (-1.0 / p)
            dx, dy, dth = dx * k, dy * k, dth * k
        # the foot turns by dth about the midpoint between the feet, then steps
        mid = se2_compose(stance, np.array([0.0, sign * 0.5 * c.spacing, 0.0]))
        mid = se2_compose(mid, np.array([dx, dy, dth]))
        return se2_compose(mid, np.array([0.0, sign * 0.5 * c.spacing, 0.0]))

    def ramp(self, current: StepCommand, target: StepCommand) -> StepCommand:
        """One step's worth of change from ``current`` toward ``target`` (energy follows at once)."""
        a = self.cfg.max_accel

        def toward(x: float, y: float, limit: float) -> float:
            return x + min(max(y - x, -limit), limit)

        return StepCommand(toward(current.vx, target.vx, a[0]), toward(current.vy, target.vy, a[1]),
                           toward(current.yaw_rate, target.yaw_rate, a[2]), target.energy)

    def _new_step(self, stance_side: str, cmd: StepCommand, square_up: bool) -> _Step:
        self._version += 1
        cmd = self._gait_cmd = self.ramp(self._gait_cmd, cmd)
        duration = self.step_time(cmd, self.step.duration if self.step is not None else None)
        swing = OTHER[stance_side]
        to = self.plan_landing(stance_side, self.feet[stance_side], cmd, duration, square_up)
        c = self.cfg
        height = swing_height(c, cmd.energy)
        return _Step(stance_side, duration, self.feet[swing].copy(), to, height)

    # ------------------------------------------------------------------ commands
    def set_command(self, cmd: StepCommand, walk: bool) -> None:
        """Velocity command and whether to keep stepping (walk mode) or come to a stand.

        While walking, a new velocity is latched at the next step boundary: re-planning the previewed steps
        on every tick of a noisy command makes the ZMP reference (and the step timing) jitter.
        """
        self._requested = cmd
        if not self.walking and cmd != self.command:
            self.command = cmd
            self._version += 1
        if (not walk) != self.stop_requested or walk != self.walking:
            self._version += 1
        if walk and not self.walking:
            self._start()
        self.stop_requested = not walk

    def _start(self) -> None:
        self._version += 1
        cmd = self.command = self._requested
        # first swing foot: the leading one when moving sideways or turning, else the right foot
        lead_left = cmd.vy > 1e-3 or (abs(cmd.vy) <= 1e-3 and cmd.yaw_rate > 1e-3)
        stance = "right" if lead_left else "left"
        self.walking = True
        self.stop_requested = False
        self._gait_cmd = StepCommand(energy=cmd.energy)
        self._zmp_from = self._current_zmp_ref()
        self.step = self._new_step(stance, cmd, square_up=False)
        # a longer first double support shifts the ZMP onto the stance foot
        self.t_step = 0.0
        self._transition = self._transition_total = self.cfg.start_delay + self.cfg.start_time
        self._version += 1

    # ------------------------------------------------------------------ timing
    def _ds_time(self, step: _Step) -> float:
        return float(np.round(self.cfg.double_support * step.duration / self.dt) * self.dt)

    def _current_zmp_ref(self) -> np.ndarray:
        return self._zmp_at(0.0)[0]

    def update(self) -> FootTargets:
        """Advance ``dt`` and return the targets for the new time."""
        self._clock += self.dt
        if self.walking and self.step is not None:
            if self._transition > 0:
                self._transition = max(0.0, self._transition - self.dt)
                if self._transition <= 0:  # the start shift replaced this step's double support
                    self.t_step = self._ds_time(self.step)
                    self._zmp_from = self._sole_zmp(self.step.stance, self.feet[self.step.stance])
            else:
                self.t_step += self.dt
                if self.t_step >= self.step.duration - 1e-9:
                    self._land()
        elif self._transition > 0:
            self._transition = max(0.0, self._transition - self.dt)
        return self.targets()

    def _land(self) -> None:
        step = self.step
        assert step is not None
        self._version += 1
        swing = OTHER[step.stance]
        squared = self._is_square(step)  # on the plan (before balance adjustments of the landing)
        self.feet[swing] = step.swing_to.copy()
        self.steps_taken += 1
        if self.stop_requested and squared:
            self.walking = False
            self.step = None
            self._zmp_from = self._sole_zmp(step.stance, self.feet[step.stance])  # as the preview planned it
            self._transition = self._transition_total = self.cfg.stop_time
            self._stand_zmp = self.midpoint_zmp()
            return
        self._zmp_from = self._sole_zmp(step.stance, self.feet[step.stance])
        self.command = self._requested  # latch the newest command at the step boundary
        self.step = self._new_step(swing, self.command, square_up=self.stop_requested)
        self.t_step = 0.0

    def _is_square(self, step: _Step) -> bool:
        """Whether the step's planned landing squares the feet up."""
        return self._square(self.feet[step.stance], step.nominal_to)

    def _square(self, stance: np.ndarray, other: np.ndarray, tol: float = 1e-3) -> bool:
        rel = self._relative(stance, other)
        return abs(rel[0]) < tol and abs(abs(rel[1]) - self.cfg.spacing) < tol and abs(rel[2]) < tol

    @staticmethod
    def _relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        c, s = np.cos(a[2]), np.sin(a[2])
        d = b[:2] - a[:2]
        return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], wrap(b[2] - a[2])])

    def transform(self, T: np.ndarray) -> None:
        """Move the whole plan rigidly by the ground-plane transform ``T`` = (dx, dy, dyaw) about the world
        origin: feet, the current step's swing endpoints and the ZMP anchors (keeps the plan consistent
        when the robot as a whole has slid or turned away from it)."""
        c, s = np.cos(T[2]), np.sin(T[2])

        def pose(p: np.ndarray) -> np.ndarray:
            return np.array([c * p[0] - s * p[1] + T[0], s * p[0] + c * p[1] + T[1], p[2] + T[2]])

        def point(p: np.ndarray) -> np.ndarray:
            return np.array([c * p[0] - s * p[1] + T[0], s * p[0] + c * p[1] + T[1]])

        self._version += 1
        self.feet = {k: pose(v) for k, v in self.feet.items()}
        if self.step is not None:
            self.step.swing_from = pose(self.step.swing_from)
            self.step.swing_to = pose(self.step.swing_to)
            self.step.nominal_to = pose(self.step.nominal_to)
        self._zmp_from = point(self._zmp_from)
        self._stand_zmp = point(self._stand_zmp)

    # ------------------------------------------------------------------ references
    def targets(self) -> FootTargets:
        feet3 = {s: np.array([f[0], f[1], 0.0, f[2]]) for s, f in self.feet.items()}
        support, phase = "double", 0.0
        if self.walking and self.step is not None and self._transition <= 0:
            step = self.step
            ds = self._ds_time(step)
            if self.t_step >= ds:
                phase = min(1.0, (self.t_step - ds) / (step.duration - ds))
                support = step.stance
                feet3[OTHER[step.stance]] = self._swing_pose(step, phase)
        self._preview = self._zmp_at(0.0, self.horizon + 1)
        return FootTargets(feet3["left"], feet3["right"], self._preview[0].copy(), support, phase)

    @staticmethod
    def _swing_pose(step: _Step, phase: float) -> np.ndarray:
        s = phase**3 * (10 - 15 * phase + 6 * phase**2)  # minimum-jerk
        a, b = step.swing_from, step.swing_to
        yaw = a[2] + s * wrap(b[2] - a[2])
        z = step.height * 0.5 * (1.0 - np.cos(2.0 * np.pi * phase))
        return np.array([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1]), z, yaw])

    def zmp_preview(self) -> np.ndarray:
        """ZMP reference at now and the next ``horizon`` samples, ``(horizon + 1, 2)``, as of the last
        :meth:`update` (or :meth:`targets`)."""
        return self._preview

    def replanned(self) -> None:
        """Tell the planner that its current step was changed from outside (e.g. a landing adjustment)."""
        self._version += 1

    def _zmp_at(self, t0: float, n: int = 1) -> np.ndarray:
        """Piecewise-smooth ZMP reference sampled at ``t0 + k dt`` for k < n, assuming the current command
        holds: the current step, then planned steps, then (if stopping) the stand midpoint. The segments
        are planned again only when the plan changed (a command, a landing, a start or stop)."""
        times = t0 + self.dt * np.arange(n)
        until = float(times[-1])
        c = self._cache
        if c is None or c[0] != self._version or c[1] < self._clock + until:
            segments = self._segments(until + 0.5)
            starts = np.array([sg[0] for sg in segments]) + self._clock
            ends = np.array([sg[1] for sg in segments]) + self._clock
            p0 = np.array([sg[2] for sg in segments])
            p1 = np.array([sg[3] for sg in segments])
            covered = float(ends[-1]) if self.walking else np.inf
            c = self._cache = (self._version, covered, starts, ends, p0, p1)
        _, _, starts, ends, p0, p1 = c
        t = times + self._clock
        # the first segment whose end lies after each sample (segments are contiguous and ordered)
        idx = np.minimum(np.searchsorted(ends - 1e-9, t, side="right"), len(ends) - 1)
        dur = ends[idx] - starts[idx]
        a = np.where(dur > 0, np.clip((t - starts[idx]) / np.where(dur > 0, dur, 1.0), 0.0, 1.0), 0.0)
        s = a * a * (3 - 2 * a)
        return p0[idx] + s[:, None] * (p1[idx] - p0[idx])

    def _segments(self, until: float) -> list[tuple[float, float, np.ndarray, np.ndarray]]:
        """(start, end, zmp_start, zmp_end) segments from now, times relative to now."""
        segs: list[tuple[float, float, np.ndarray, np.ndarray]] = []
        if not self.walking or self.step is None:
            p_end = self._stand_zmp
            if self._transition > 0:
                done = self._transition_total - self._transition
                start = -done
                segs.append((start, start + self._transition_total, self._zmp_from, p_end))
            segs.append((segs[-1][1] if segs else 0.0, until + 1.0, p_end, p_end))
            return segs
        t = 0.0
        step = self.step
        feet = {s: f.copy() for s, f in self.feet.items()}
        zmp_from = self._zmp_from
        floor = -np.inf  # segments already cover times before this
        if self._transition > 0:
            done = self._transition_total - self._transition
            p1 = self._sole_zmp(step.stance, feet[step.stance])
            hold = self.cfg.start_delay
            if hold > 0:
                segs.append((-done, -done + hold, zmp_from, zmp_from))
            segs.append((-done + hold, self._transition, zmp_from, p1))
            t = floor = self._transition
            zmp_from = p1
            t_into = self._ds_time(step)  # the start shift replaces this step's double support
        else:
            t_into = self.t_step
        stopping = self.stop_requested
        gait_cmd = self._gait_cmd
        while t < until:
            ds = self._ds_time(step)
            stance_p = self._sole_zmp(step.stance, feet[step.stance])
            start = t - t_into
            if ds > 0 and start >= floor - 1e-12:
                segs.append((start, start + ds, zmp_from, stance_p))
            segs.append((max(start + ds, floor), start + step.duration, stance_p, stance_p))
            t = start + step.duration
            # land and plan the next step
            swing = OTHER[step.stance]
            feet[swing] = step.swing_to.copy()
            squared = self._square(feet[step.stance], feet[swing])
            if stopping and squared:
                mid = 0.5 * (self._sole_zmp("left", feet["left"], inset=False)
                             + self._sole_zmp("right", feet["right"], inset=False))
                segs.append((t, t + self.cfg.stop_time, stance_p, mid))
                segs.append((t + self.cfg.stop_time, until + 1.0, mid, mid))
                return segs
            gait_cmd = self.ramp(gait_cmd, self.command)
            duration = self.step_time(gait_cmd, step.duration)
            to = self.plan_landing(swing, feet[swing], gait_cmd, duration, square_up=stopping)
            step = _Step(swing, duration, feet[step.stance].copy(), to, step.height)
            zmp_from = stance_p
            t_into = 0.0
        return segs
