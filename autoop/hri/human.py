"""A seeded, kinematic simulated person in a mocap capture volume, for simulated human-robot interaction.

What is recorded of the person is their HEAD (hat) pose, world frame, ``(x, y, z, qw, qx, qy, qz)`` (see
:mod:`interface.poses`). The person is a participant with a style (:class:`Participant`) who runs an activity
state machine (:data:`ACTIVITIES`) and reacts to the robot:

* **Activities** have random durations and are drawn with weights from the participant's style (curious
  people approach and circle the robot, restless ones move more than they stand), with a little boredom
  (activities not done for a while become likelier) and a dislike of repeating the last one:

  - ``wander``: walk to random goals inside the volume, pausing briefly at each;
  - ``approach``: walk up to the robot, stop at ``personal_space`` from it, face it and watch it a while;
  - ``pass_by``: walk past the robot at about 1 m lateral offset to a point beyond it;
  - ``stand``: stop for 2-6 s, sometimes turning the body to face the robot, the head drifting toward it;
  - ``circle``: walk around the robot at a radius of about 1.2-2 m;
  - ``back_off``: walk 1-2 m away from the robot;
  - ``leave``: walk to a point 0.5-1.5 m *outside* the capture volume (untracked there), wait a few
    seconds, then come back inside.

* **Reaction**: when the robot is closer than ``personal_space`` and the person is not approaching or
  standing, they steer away and step back (a small holonomic step on top of the walk). A robot that comes
  within ``0.6 * personal_space`` of a standing/approaching person makes them back off.

* **Motion** is unicycle-like on the ground: forward speed tracks a desired speed under the participant's
  acceleration limit (slowing down on arrival and in sharp turns), heading rate is limited by the
  participant's turn rate and by a lateral-acceleration limit. Ground speed never exceeds
  :data:`MAX_SPEED`. Steps longer than :data:`MAX_SUBSTEP` are integrated in substeps.

* **Head**: position = ground xy, height ``head_height`` plus a ~1-2 cm vertical bob at about 2 Hz while
  walking. Yaw follows the body heading (looking slightly into turns), with glances at the robot (Poisson at
  ``glance_rate``, 0.5-1.5 s each, offset from the body limited to +-1.2 rad, smoothed); when standing the
  head drifts toward the robot. Pitch is slightly down, more so when looking at the (~0.6 m tall) robot at
  close range. The orientation is yaw (about world z) then pitch (about the head's y axis, + looks down),
  i.e. ``quat_mul(quat_from_yaw(yaw), quat_from_axis_angle((0, 1, 0), pitch))``, unit, sign-canonical.

* **Habits** (:class:`Habits`) bend this for scenarios the training recordings do not hold (the fidelity
  benchmark's held-out people, :mod:`autoop.hri.scenarios`): a person who ignores the robot (no reaction,
  no glances, never approaches), one who stands still for long, one who passes close by. The default
  habits are the person described above, draw for draw.

All randomness comes from the generator passed in, so a seed gives the same person and trajectory.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from embodiments.scene import CaptureVolume

ACTIVITIES: tuple[str, ...] = ("wander", "approach", "pass_by", "stand", "circle", "back_off", "leave")

#: Hard cap on ground speed, m/s.
MAX_SPEED: float = 1.5
#: Slowest cruise speed while walking, m/s.
MIN_WALK_SPEED: float = 0.3
#: Cap on centripetal acceleration while walking (limits the turn rate at speed), m/s^2.
LATERAL_ACCEL: float = 1.6
#: Fastest step away from the robot (holonomic, on top of the walk), m/s, and its acceleration, m/s^2.
STEP_SPEED: float = 0.5
STEP_ACCEL: float = 1.0
#: Largest integration step, s; longer steps are split.
MAX_SUBSTEP: float = 0.05
#: Height of the robot part the person looks at, m (the robot is about 0.6 m tall).
ROBOT_LOOK_HEIGHT: float = 0.45
#: Largest head yaw offset from the body heading, rad.
HEAD_YAW_LIMIT: float = 1.2
#: Distance at which a goal counts as reached, m.
ARRIVE_TOL: float = 0.25

#: Sampling ranges of the participant attributes (also the documented ranges).
PARTICIPANT_RANGES: dict[str, tuple[float, float]] = {
    "head_height": (1.5, 1.9),
    "speed": (0.6, 1.3),
    "accel": (0.5, 1.2),
    "turn_rate": (1.5, 3.0),
    "personal_space": (0.8, 1.6),
    "curiosity": (0.0, 1.0),
    "restlessness": (0.0, 1.0),
    "glance_rate": (0.1, 0.5),
}


@dataclass(frozen=True)
class Participant:
    """A participant's style. Ranges are those of :data:`PARTICIPANT_RANGES` (checked loosely)."""

    id: str                 # e.g. "p03"
    head_height: float      # m, 1.5-1.9
    speed: float            # preferred walking speed m/s, 0.6-1.3 (never above 1.5 nor below 0.3)
    accel: float            # m/s^2, 0.5-1.2
    turn_rate: float        # max heading rate rad/s, 1.5-3.0
    personal_space: float   # m, 0.8-1.6: distance it keeps from the robot
    curiosity: float        # 0-1: weight of approach/circle activities
    restlessness: float     # 0-1: weight of moving vs standing
    glance_rate: float      # glances at the robot per second, 0.1-0.5

    def __post_init__(self) -> None:
        for f in fields(self):
            if f.name != "id" and not math.isfinite(getattr(self, f.name)):
                raise ValueError(f"participant {self.id!r}: {f.name} = {getattr(self, f.name)!r} is not finite")
        checks = (
            ("head_height", 1.0 <= self.head_height <= 2.2, "in [1.0, 2.2] m"),
            ("speed", MIN_WALK_SPEED <= self.speed <= MAX_SPEED, f"in [{MIN_WALK_SPEED}, {MAX_SPEED}] m/s"),
            ("accel", self.accel > 0, "positive"),
            ("turn_rate", self.turn_rate > 0, "positive"),
            ("personal_space", self.personal_space > 0, "positive"),
            ("curiosity", 0.0 <= self.curiosity <= 1.0, "in [0, 1]"),
            ("restlessness", 0.0 <= self.restlessness <= 1.0, "in [0, 1]"),
            ("glance_rate", self.glance_rate >= 0, "non-negative"),
        )
        for name, ok, want in checks:
            if not ok:
                raise ValueError(f"participant {self.id!r}: {name} = {getattr(self, name)!r}, expected {want}")


@dataclass(frozen=True)
class Habits:
    """How a person deals with the robot, beyond their :class:`Participant` style.

    Attributes:
        reacts: steps away from a robot inside ``personal_space``, backs off from one that comes close,
            glances at it, watches and faces it, approaches and circles it. False: the robot is not there
            for this person (approach, circle and back_off are never chosen).
        activity_weights: ``(activity, factor)`` pairs multiplying the style's activity weights.
        stand_seconds: ``(low, high)`` duration of a ``stand`` (s, uniform); None: the style's 2-6 s.
        pass_offset: ``(low, high)`` lateral offset of a ``pass_by`` from the robot, m (uniform).
    """

    reacts: bool = True
    activity_weights: tuple[tuple[str, float], ...] = ()
    stand_seconds: tuple[float, float] | None = None
    pass_offset: tuple[float, float] = (0.85, 1.15)

    def __post_init__(self) -> None:
        for name, factor in self.activity_weights:
            if name not in ACTIVITIES:
                raise ValueError(f"habits: unknown activity {name!r}; known: {', '.join(ACTIVITIES)}")
            if not (math.isfinite(factor) and factor >= 0):
                raise ValueError(f"habits: weight factor of {name} = {factor!r}, expected a finite number >= 0")
        for label, pair in (("stand_seconds", self.stand_seconds), ("pass_offset", self.pass_offset)):
            if pair is not None and not (len(pair) == 2 and all(math.isfinite(v) for v in pair)
                                         and 0 <= pair[0] <= pair[1]):
                raise ValueError(f"habits: {label} = {pair!r}, expected finite (low, high) with 0 <= low <= high")

    def factor(self, activity: str) -> float:
        return float(dict(self.activity_weights).get(activity, 1.0))


def sample_participants(n: int, seed: int, ranges: dict[str, tuple[float, float]] | None = None) -> list[Participant]:
    """``n`` participants ``p00, p01, ...`` with distinct styles, deterministic in ``seed``.

    Each attribute is Latin-hypercube sampled over its range (``ranges``, default
    :data:`PARTICIPANT_RANGES`; every attribute must be given): the ``n`` values fall one in each of ``n``
    equal strata (randomly paired across attributes), so the group spans the range and no two share a value.
    """
    if n < 0:
        raise ValueError(f"n = {n}: expected a non-negative number of participants")
    ranges = PARTICIPANT_RANGES if ranges is None else ranges
    if set(ranges) != set(PARTICIPANT_RANGES):
        raise ValueError(f"participant ranges: expected exactly {', '.join(PARTICIPANT_RANGES)}, got "
                         f"{', '.join(ranges)}")
    rng = np.random.default_rng(seed)
    values: dict[str, np.ndarray] = {}
    for name in PARTICIPANT_RANGES:
        lo, hi = ranges[name]
        u = (rng.permutation(n) + rng.random(n)) / max(n, 1)
        values[name] = lo + (hi - lo) * u
    return [
        Participant(id=f"p{i:02d}", **{name: float(round(v[i], 4)) for name, v in values.items()})
        for i in range(n)
    ]


def _wrap(a: float) -> float:
    """Angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _clip(v: float, lo: float, hi: float) -> float:
    return lo if v < lo else min(v, hi)


def head_quat(yaw: float, pitch: float) -> tuple[float, float, float, float]:
    """Unit, sign-canonical ``(w, x, y, z)`` of yaw about world z then pitch about the head's y axis.

    Closed form of ``canonical_quat(quat_mul(quat_from_yaw(yaw), quat_from_axis_angle((0, 1, 0), pitch)))``
    (the interface helpers; the tests check the two agree), scalar so the simulation stays fast.
    """
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cp, sp = math.cos(0.5 * pitch), math.sin(0.5 * pitch)
    q = [cy * cp, -sy * sp, cy * sp, sy * cp]
    norm = math.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    q = [c / norm for c in q]
    first = next((c for c in q if c != 0.0), 1.0)
    if first < 0:
        q = [-c for c in q]
    return q[0], q[1], q[2], q[3]


class SimulatedHuman:
    """A participant walking in ``volume``, reacting to the robot; :meth:`step` returns the head pose.

    Construction resets the person (one random start), so :meth:`step` can be called at once.
    """

    def __init__(self, participant: Participant, volume: CaptureVolume, rng: np.random.Generator,
                 habits: Habits = Habits()) -> None:
        self.participant = participant
        self.habits = habits
        self.volume = volume
        self._rng = rng
        self._cx, self._cy = float(volume.center[0]), float(volume.center[1])
        self._hx, self._hy = 0.5 * float(volume.size[0]), 0.5 * float(volume.size[1])
        self.reset()

    # ----------------------------------------------------------------------------------------- public API

    @property
    def activity(self) -> str:
        """The current activity, one of :data:`ACTIVITIES`."""
        return self._activity

    @property
    def velocity(self) -> np.ndarray:
        """Ground velocity ``(vx, vy)``, m/s, world frame."""
        return np.array([self._vx, self._vy])

    def reset(self, position: np.ndarray | None = None, heading: float | None = None) -> np.ndarray:
        """Place the person standing still and return the head pose ``(7,)``.

        ``position``: ground xy (a longer array's first two numbers); default a random point inside the
        volume at least 1.5 m from the world origin. ``heading``: body yaw, rad; default random.
        """
        if position is None:
            x, y = self._random_inside(0.3, avoid=(0.0, 0.0, 1.5))
        else:
            pos = np.asarray(position, dtype=np.float64).reshape(-1)
            if pos.size < 2 or not np.isfinite(pos[:2]).all():
                raise ValueError(f"position {position!r}: expected finite ground (x, y)")
            x, y = float(pos[0]), float(pos[1])
        if heading is None:
            heading = float(self._rng.uniform(-math.pi, math.pi))
        elif not math.isfinite(heading):
            raise ValueError(f"heading {heading!r} is not finite")
        self._x, self._y = x, y
        self._heading = _wrap(float(heading))
        self._v = 0.0                      # forward (walking) speed along the heading
        self._sx = self._sy = 0.0          # holonomic step-away velocity
        self._vx = self._vy = 0.0          # ground velocity
        self._omega = 0.0
        self._time = 0.0
        self._robot = (0.0, 0.0)
        # Head state.
        self._yaw_off = 0.0                # head yaw relative to the body heading
        self._pitch = 0.06
        self._yaw_noise = 0.0
        self._pitch_noise = 0.0
        self._glance_left = 0.0
        self._bob_phase = float(self._rng.uniform(0.0, 2.0 * math.pi))
        self._bob = 0.0
        # Activity state: a short stand, then the state machine picks with the robot in view.
        self._last_done = dict.fromkeys(ACTIVITIES, 0.0)
        self._prev = ""
        self._begin("stand", short=True)
        return self._head_pose()

    def step(self, dt: float, robot_pose: np.ndarray) -> np.ndarray:
        """Advance ``dt`` seconds given the robot's world root pose ``(7,)``; return the head pose ``(7,)``."""
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt = {dt!r}: expected a positive, finite time step")
        robot = np.asarray(robot_pose, dtype=np.float64).reshape(-1)
        if robot.size < 2 or not np.isfinite(robot[:2]).all():
            raise ValueError("robot_pose: expected a finite world pose (x, y, z, qw, qx, qy, qz)")
        self._robot = (float(robot[0]), float(robot[1]))
        n = max(1, math.ceil(dt / MAX_SUBSTEP - 1e-9))
        h = dt / n
        for _ in range(n):
            self._advance(h)
        return self._head_pose()

    # ----------------------------------------------------------------------------------------- geometry

    def _inside(self, x: float, y: float, margin: float = 0.0) -> bool:
        return abs(x - self._cx) <= self._hx - margin and abs(y - self._cy) <= self._hy - margin

    def _clip_inside(self, x: float, y: float, margin: float) -> tuple[float, float]:
        mx, my = min(margin, self._hx), min(margin, self._hy)
        return (_clip(x, self._cx - self._hx + mx, self._cx + self._hx - mx),
                _clip(y, self._cy - self._hy + my, self._cy + self._hy - my))

    def _random_inside(self, margin: float, avoid: tuple[float, float, float] | None = None,
                       tries: int = 24) -> tuple[float, float]:
        """A uniform point inside the volume (``margin`` in from its edges), at least ``avoid[2]`` from
        ``avoid[:2]`` if possible (otherwise the farthest of the tries)."""
        mx, my = min(margin, 0.9 * self._hx), min(margin, 0.9 * self._hy)
        best, best_d = (self._cx, self._cy), -1.0
        for _ in range(tries):
            x = self._cx + float(self._rng.uniform(-self._hx + mx, self._hx - mx))
            y = self._cy + float(self._rng.uniform(-self._hy + my, self._hy - my))
            if avoid is None:
                return x, y
            d = math.hypot(x - avoid[0], y - avoid[1])
            if d >= avoid[2]:
                return x, y
            if d > best_d:
                best, best_d = (x, y), d
        return best

    def _robot_dist(self) -> tuple[float, float, float]:
        """Distance to the robot and the unit vector from the robot to the person."""
        dx, dy = self._x - self._robot[0], self._y - self._robot[1]
        d = math.hypot(dx, dy)
        if d < 1e-6:
            return d, math.cos(self._heading + math.pi), math.sin(self._heading + math.pi)
        return d, dx / d, dy / d

    # ----------------------------------------------------------------------------------------- activities

    def _weights(self) -> list[float]:
        p = self.participant
        c, r = p.curiosity, p.restlessness
        base = {
            "wander": 0.6 + 0.8 * r,
            "approach": 0.1 + 1.6 * c,
            "pass_by": 0.3 + 0.5 * r,
            "stand": 0.3 + 0.9 * (1.0 - r),
            "circle": 0.05 + 1.4 * c,
            "back_off": 0.2 + 0.3 * (1.0 - c),
            "leave": 0.12 + 0.2 * r,
        }
        d, _, _ = self._robot_dist()
        out = []
        for a in ACTIVITIES:
            w = base[a] * (1.0 + min(3.0, (self._time - self._last_done[a]) / 60.0))  # boredom
            if a == self._prev:
                w *= 0.7 if a == "wander" else 0.3
            if a == "back_off" and d < p.personal_space + 0.5 and self._prev in ("approach", "stand", "circle"):
                w *= 2.5
            if a == "leave" and not self._inside(self._x, self._y):
                w = 0.0
            if a == "approach" and d < p.personal_space + 0.3 + self._v ** 2 / (1.2 * p.accel):
                w = 0.0  # already close (or too close to stop in time): nothing to approach
            if not self.habits.reacts and a in ("approach", "circle", "back_off"):
                w = 0.0
            out.append(w * self.habits.factor(a))
        return out

    def _next_activity(self) -> None:
        if not self._inside(self._x, self._y):
            choice = "wander"  # a person left outside (a timed-out leave) comes back in first
        else:
            w = np.asarray(self._weights())
            choice = ACTIVITIES[int(self._rng.choice(len(ACTIVITIES), p=w / w.sum()))]
        self._begin(choice)

    def _begin(self, activity: str, short: bool = False) -> None:
        """Start ``activity``: its goal, cruise speed, timeout and flags."""
        rng, p = self._rng, self.participant
        if self._prev:
            self._last_done[self._prev] = self._time
        self._prev = self._activity = activity
        self._t = 0.0
        self._phase = "go"
        self._goal: tuple[float, float] | None = None
        self._waypoints: list[tuple[float, float]] = []
        self._face = self._watch = False
        self._cruise = p.speed * float(rng.uniform(0.9, 1.1))
        rx, ry = self._robot
        _, ux, uy = self._robot_dist()
        if activity == "wander":
            self._t_max = float(rng.uniform(6.0, 16.0)) * (0.7 + 0.6 * p.restlessness)
            self._goal = self._wander_goal()
        elif activity == "approach":
            self._t_max = 25.0
            self._cruise *= 0.85
            theta = math.atan2(uy, ux) + float(rng.uniform(-0.4, 0.4))
            self._approach_dir = (math.cos(theta), math.sin(theta))
            self._dwell = float(rng.uniform(1.0, 4.0)) * (0.5 + p.curiosity)
        elif activity == "pass_by":
            self._t_max = 30.0
            side = 1.0 if rng.random() < 0.5 else -1.0
            nx, ny = -uy * side, ux * side                      # lateral unit
            off = float(rng.uniform(*self.habits.pass_offset))
            beyond = float(rng.uniform(1.5, 2.5))
            w1 = (rx + nx * off, ry + ny * off)
            w2 = self._clip_inside(w1[0] - ux * beyond, w1[1] - uy * beyond, 0.3)
            self._waypoints = [self._clip_inside(*w1, 0.3), w2]
        elif activity == "stand":
            self._t_max = float(rng.uniform(0.5, 1.5)) if short else 2.0 + float(rng.random()) * (
                4.0 - 2.0 * p.restlessness)
            if not short:
                if self.habits.stand_seconds is not None:
                    self._t_max = float(rng.uniform(*self.habits.stand_seconds))
                self._face = rng.random() < 0.35 + 0.4 * p.curiosity and self.habits.reacts
                self._watch = rng.random() < 0.75 and self.habits.reacts
        elif activity == "circle":
            self._t_max = float(rng.uniform(6.0, 14.0)) * (0.5 + p.curiosity)
            self._cruise *= 0.75
            self._circle_r = _clip(p.personal_space + float(rng.uniform(0.1, 0.5)), 1.2, 2.2)
            self._circle_dir = 1.0 if rng.random() < 0.5 else -1.0
        elif activity == "back_off":
            self._t_max = 8.0
            self._cruise *= 0.9
            self._goal = self._back_off_goal()
        elif activity == "leave":
            self._t_max = 60.0
            self._goal = self._leave_goal()
        else:  # pragma: no cover - internal names only
            raise ValueError(f"unknown activity {activity!r}")

    def _wander_goal(self) -> tuple[float, float]:
        rx, ry = self._robot
        return self._random_inside(0.4, avoid=(rx, ry, self.participant.personal_space + 0.3))

    def _back_off_goal(self) -> tuple[float, float]:
        """1-2 m away from the robot, inside the volume: the best of a few directions away from it (scored
        by the distance gained from the robot and, near a wall, by actually moving)."""
        _, ux, uy = self._robot_dist()
        base = math.atan2(uy, ux)
        best, best_score = (self._x, self._y), -math.inf
        rx, ry = self._robot
        for _ in range(8):
            a = base + float(self._rng.uniform(-1.3, 1.3))
            dist = float(self._rng.uniform(1.0, 2.0))
            g = self._clip_inside(self._x + dist * math.cos(a), self._y + dist * math.sin(a), 0.3)
            score = math.hypot(g[0] - rx, g[1] - ry) + 0.5 * min(math.hypot(g[0] - self._x, g[1] - self._y), 1.0)
            if score > best_score:
                best, best_score = g, score
        return best

    def _leave_goal(self) -> tuple[float, float]:
        """A point 0.5-1.5 m outside the volume, past the nearest edges (likelier the nearer)."""
        rng = self._rng
        edges = (  # (distance to edge, index)
            (self._cx + self._hx - self._x, 0), (self._x - (self._cx - self._hx), 1),
            (self._cy + self._hy - self._y, 2), (self._y - (self._cy - self._hy), 3),
        )
        w = np.array([math.exp(-max(e, 0.0) / 1.5) for e, _ in edges])
        k = edges[int(rng.choice(4, p=w / w.sum()))][1]
        out = float(rng.uniform(0.6, 1.4))  # reached within 0.1 m: 0.5-1.5 m out
        along = float(rng.uniform(-1.5, 1.5))
        if k in (0, 1):
            x = self._cx + (self._hx + out) * (1.0 if k == 0 else -1.0)
            y = _clip(self._y + along, self._cy - 0.8 * self._hy, self._cy + 0.8 * self._hy)
        else:
            y = self._cy + (self._hy + out) * (1.0 if k == 2 else -1.0)
            x = _clip(self._x + along, self._cx - 0.8 * self._hx, self._cx + 0.8 * self._hx)
        return x, y

    def _update_activity(self) -> tuple[tuple[float, float] | None, float]:
        """Advance the activity state machine; return the current goal (None: stay) and the distance over
        which to slow down (to the final goal of the activity, inf: no slowing)."""
        p = self.participant
        rx, ry = self._robot
        d, ux, uy = self._robot_dist()
        act = self._activity
        if act in ("stand", "approach") and d < 0.6 * p.personal_space and self._t > 0.5 and self.habits.reacts:
            self._begin("back_off")  # the robot came too close: step back
            act = "back_off"
        if self._t >= self._t_max and not (act == "leave" and self._phase == "wait"):
            self._next_activity()
            act = self._activity
        def dist_goal(g: tuple[float, float]) -> float:
            return math.hypot(g[0] - self._x, g[1] - self._y)

        if act == "wander":
            if self._phase == "pause":
                if self._t >= self._pause_end:
                    self._phase, self._goal = "go", self._wander_goal()
            elif self._goal is not None and dist_goal(self._goal) < ARRIVE_TOL:
                self._phase, self._goal = "pause", None
                self._pause_end = self._t + float(self._rng.uniform(0.0, 1.5))
            return self._goal, dist_goal(self._goal) if self._goal else 0.0
        if act == "approach":
            if self._phase == "go":
                g = (rx + p.personal_space * self._approach_dir[0], ry + p.personal_space * self._approach_dir[1])
                if dist_goal(g) < ARRIVE_TOL or d < p.personal_space:
                    self._phase, self._face, self._watch = "dwell", True, True
                    self._t_max = min(self._t_max, self._t + self._dwell)
                    return None, 0.0
                return g, dist_goal(g)
            return None, 0.0
        if act == "pass_by":
            while self._waypoints and len(self._waypoints) > 1 and dist_goal(self._waypoints[0]) < 0.6:
                self._waypoints.pop(0)
            if not self._waypoints or dist_goal(self._waypoints[-1]) < ARRIVE_TOL:
                self._t_max = self._t  # done
                self._waypoints = []
                return None, 0.0
            g = self._waypoints[0]
            rest = sum(math.hypot(b[0] - a[0], b[1] - a[1]) for a, b in zip(self._waypoints, self._waypoints[1:]))
            return g, dist_goal(g) + rest
        if act == "stand":
            return None, 0.0
        if act == "circle":
            phi = math.atan2(uy, ux) + self._circle_dir * 0.7
            g = self._clip_inside(rx + self._circle_r * math.cos(phi), ry + self._circle_r * math.sin(phi), 0.3)
            return g, math.inf
        if act == "back_off":
            if self._goal is None or dist_goal(self._goal) < ARRIVE_TOL:
                self._t_max = self._t
                return None, 0.0
            return self._goal, dist_goal(self._goal)
        # leave: go out, wait, come back in.
        if self._phase == "go" and self._goal is not None and dist_goal(self._goal) < 0.4 * ARRIVE_TOL:
            self._phase, self._goal, self._face = "wait", None, self.habits.reacts
            self._wait_end = self._t + float(self._rng.uniform(2.0, 6.0))
        elif self._phase == "wait" and self._t >= self._wait_end:
            self._phase, self._face = "return", False
            self._goal = self._random_inside(0.6, avoid=(rx, ry, p.personal_space + 0.3))
        elif self._phase == "return" and self._goal is not None and dist_goal(self._goal) < ARRIVE_TOL:
            self._t_max = self._t
            self._goal = None
        return self._goal, dist_goal(self._goal) if self._goal else 0.0

    # ----------------------------------------------------------------------------------------- dynamics

    def _advance(self, h: float) -> None:
        p, rng = self.participant, self._rng
        self._time += h
        self._t += h
        goal, slow_dist = self._update_activity()
        act = self._activity
        d, ux, uy = self._robot_dist()
        rx, ry = self._robot

        # Desired heading and forward speed.
        if goal is not None:
            ex, ey = goal[0] - self._x, goal[1] - self._y
            dist = math.hypot(ex, ey)
            dirx, diry = (ex / dist, ey / dist) if dist > 1e-6 else (math.cos(self._heading), math.sin(self._heading))
            v_des = max(MIN_WALK_SPEED, min(self._cruise, MAX_SPEED - 0.1))
            if math.isfinite(slow_dist):
                v_des = min(v_des, math.sqrt(2.0 * 0.6 * p.accel * max(slow_dist - 0.05, 0.0)))
        else:
            dirx = diry = 0.0
            v_des = 0.0
        # Repulsion: too close to the robot and not meaning to be.
        step_tx = step_ty = 0.0
        if d < p.personal_space and act not in ("approach", "stand") and self.habits.reacts:
            strength = (p.personal_space - d) / p.personal_space
            step_tx, step_ty = ux * STEP_SPEED * min(1.0, 2.0 * strength), uy * STEP_SPEED * min(1.0, 2.0 * strength)
            if goal is not None:
                dirx, diry = dirx + 2.5 * strength * ux, diry + 2.5 * strength * uy
        if goal is not None and (dirx or diry):
            heading_des = math.atan2(diry, dirx)
        elif self._face:
            heading_des = math.atan2(-uy, -ux)
        else:
            heading_des = self._heading
        if act == "stand" and self._watch and abs(_wrap(math.atan2(-uy, -ux) - self._heading)) > HEAD_YAW_LIMIT:
            self._face = True  # a watcher whose head cannot reach the robot turns the body to it
        err = _wrap(heading_des - self._heading)
        v_des *= _clip((math.cos(err) + 0.5) / 1.5, 0.0, 1.0)  # slow down to turn, turn in place if behind

        # Forward speed under the acceleration limit, heading under the turn-rate and lateral limits.
        self._v += _clip(v_des - self._v, -p.accel * h, p.accel * h)
        self._v = _clip(self._v, 0.0, MAX_SPEED)
        turn = p.turn_rate if goal is not None else 0.6 * p.turn_rate
        omega_max = min(turn, LATERAL_ACCEL / max(self._v, 1e-3))
        self._omega = _clip(4.0 * err, -omega_max, omega_max)
        self._heading = _wrap(self._heading + self._omega * h)
        ds_x, ds_y = step_tx - self._sx, step_ty - self._sy
        ds = math.hypot(ds_x, ds_y)
        if ds > STEP_ACCEL * h:
            ds_x, ds_y = ds_x * STEP_ACCEL * h / ds, ds_y * STEP_ACCEL * h / ds
        self._sx += ds_x
        self._sy += ds_y
        vx = self._v * math.cos(self._heading) + self._sx
        vy = self._v * math.sin(self._heading) + self._sy
        speed = math.hypot(vx, vy)
        if speed > MAX_SPEED:
            s = MAX_SPEED / speed
            vx, vy = vx * s, vy * s
            self._v *= s
            self._sx *= s
            self._sy *= s
            speed = MAX_SPEED
        self._vx, self._vy = vx, vy
        self._x += vx * h
        self._y += vy * h

        # Vertical head bob: about 2 Hz at 1 m/s, 1-2 cm, fading out when stopping.
        self._bob_phase = (self._bob_phase + 2.0 * math.pi * (1.4 + 0.6 * min(speed, MAX_SPEED)) * h) % (2 * math.pi)
        self._bob = 0.015 * min(speed, 1.2) * math.sin(self._bob_phase)

        # Head yaw: along the body (into turns), glances and watching toward the robot.
        bearing = math.atan2(ry - self._y, rx - self._x)
        rel = _wrap(bearing - self._heading)
        if self._glance_left > 0.0:
            self._glance_left -= h
        else:
            rate = p.glance_rate * {"circle": 1.8, "pass_by": 1.3, "stand": 1.5}.get(act, 1.0) * self.habits.reacts
            if rng.random() < 1.0 - math.exp(-rate * h):
                self._glance_left = float(rng.uniform(0.5, 1.5))
        watching = self._watch or (act == "approach" and self._phase == "go")
        looking = watching or self._glance_left > 0.0
        a = math.exp(-h / 2.0)  # slow noise (Ornstein-Uhlenbeck, 2 s)
        self._yaw_noise = a * self._yaw_noise + math.sqrt(1 - a * a) * 0.06 * float(rng.standard_normal())
        self._pitch_noise = a * self._pitch_noise + math.sqrt(1 - a * a) * 0.02 * float(rng.standard_normal())
        if looking:
            target = _clip(rel, -HEAD_YAW_LIMIT, HEAD_YAW_LIMIT) + 0.3 * self._yaw_noise
            tau = 0.7 if watching and self._glance_left <= 0.0 else 0.15
        else:
            target = _clip(self._yaw_noise + 0.25 * self._omega, -0.5, 0.5)
            tau = 0.3
        delta = (target - self._yaw_off) * (1.0 - math.exp(-h / tau))
        self._yaw_off = _clip(self._yaw_off + _clip(delta, -3.5 * h, 3.5 * h), -HEAD_YAW_LIMIT, HEAD_YAW_LIMIT)

        # Head pitch: slightly down; more when looking at the robot close by, as far as the head faces it.
        base = 0.08 if speed > 0.2 else 0.04
        target_pitch = base
        if looking:
            look = _clip(0.5 * math.atan2(p.head_height - ROBOT_LOOK_HEIGHT, max(d, 0.3)), 0.0, 0.6)
            facing = max(0.0, math.cos(rel - self._yaw_off))
            target_pitch = base + facing * max(0.0, look - base)
        target_pitch += self._pitch_noise
        self._pitch += (target_pitch - self._pitch) * (1.0 - math.exp(-h / 0.3))

    def _head_pose(self) -> np.ndarray:
        yaw = _wrap(self._heading + self._yaw_off)
        q = head_quat(yaw, self._pitch)
        return np.array([self._x, self._y, self.participant.head_height + self._bob, *q])
