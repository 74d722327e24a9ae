"""A scripted expert operator: one stochastic policy per mood, driving the robot with a gamepad.

What the operator sees: the person's head pose in the robot-heading frame (x ahead, y left, z height; or
None while the person is untracked), the robot's measured velocity and mode, and the time. What it does:
the 10 normalized channels, the mode, and rare behavior button presses, following the paper's Table I:

* default: follows the person at a comfortable distance, faces them, retreats when approached, looks at
  them in stand mode;
* angry: ignores the person, walks away when approached, shakes its head, angry animations;
* sad: walks away slowly, shakes its head, looks mostly at the ground;
* shy: approaches carefully, stops often, looks down, avoids eye contact;
* happy: turns in circles, runs after the person, dances and jumps often.

Like a human thumb: it reacts to what it saw ``reaction_delay`` ago, its sticks lag their targets
(first-order, ``smoothing`` s), carry low-passed noise and a small dead zone, and it switches modes and
presses behavior buttons at random (Poisson) rates, so the discrete classes are rare, as in real data.
The operator thinks in physical units and converts them to stick values with the robot's capabilities.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from embodiments.capabilities import Capabilities
from interface import CHANNEL_NAMES, HIGH, LOW, MOODS, CommandFrame, UnknownNameError, behavior, channel_index
from interface.timing import DT


@dataclass(frozen=True)
class OperatorStyle:
    """How this operator's thumb behaves.

    Attributes:
        reaction_delay: seconds between seeing and acting.
        smoothing: time constant of the sticks following their targets (s).
        noise: standard deviation of the stick noise (normalized units), low-passed over ``noise_time``.
        dead_zone: stick values smaller than this read as 0.
        behavior_rate: multiplier on every mood's behavior rates.
    """

    reaction_delay: float = 0.22
    smoothing: float = 0.18
    noise: float = 0.04
    noise_time: float = 0.4
    dead_zone: float = 0.03
    behavior_rate: float = 1.0


def sample_style(rng: np.random.Generator) -> OperatorStyle:
    """A random operator's thumb: reaction 0.15-0.3 s, stick lag 0.12-0.25 s, noise 0.02-0.05 (what every
    collection, evaluation and DAgger round draws per episode)."""
    return OperatorStyle(reaction_delay=float(rng.uniform(0.15, 0.3)), smoothing=float(rng.uniform(0.12, 0.25)),
                         noise=float(rng.uniform(0.02, 0.05)))


@dataclass(frozen=True)
class MoodPolicy:
    """Parameters of one mood's policy (physical units).

    Attributes:
        distance: preferred distance to the person (m), or None to ignore them.
        flee_distance: closer than this, turn away and walk off (m); None never flees.
        max_speed: forward speed limit (m/s). energy: gait energy (0-1).
        face: 1 faces the person, -1 turns away, 0 does not care.
        head_pitch: bias of the head pitch (rad, + down). gaze: 1 looks at the person, -1 looks away.
        stand_rate, walk_rate: per-second rates of switching to stand / back to walk when idle.
        behaviors: behavior name -> presses per minute.
        spin_rate: per-second rate of starting a circle-turning phase (happy).
    """

    distance: float | None
    flee_distance: float | None
    max_speed: float
    energy: float
    face: float
    head_pitch: float
    gaze: float
    stand_rate: float
    walk_rate: float
    behaviors: Mapping[str, float] = field(default_factory=dict)
    spin_rate: float = 0.0


POLICIES: dict[str, MoodPolicy] = {
    "default": MoodPolicy(1.2, 0.7, 0.45, 0.2, 1.0, 0.0, 1.0, 0.25, 0.2,
                          {"nod": 1.2, "bow": 0.5, "look_around": 0.5}),
    "happy": MoodPolicy(0.9, None, 0.5, 0.9, 1.0, -0.1, 1.0, 0.25, 0.3,
                        {"dance": 1.5, "jump": 1.5, "spin": 0.6, "nod": 0.6, "wiggle": 1.0, "hop": 1.0},
                        spin_rate=0.06),
    "sad": MoodPolicy(None, 2.5, 0.18, 0.0, -1.0, 0.45, -0.5, 0.15, 0.1,
                      {"head_shake": 1.5, "sigh": 1.5, "look_away": 1.0}),
    "angry": MoodPolicy(None, 1.8, 0.4, 0.6, -1.0, -0.05, -1.0, 0.2, 0.15,
                        {"head_shake": 2.5, "stomp": 1.5, "huff": 1.5}),
    "shy": MoodPolicy(1.6, 0.9, 0.15, 0.0, 1.0, 0.4, -0.6, 0.35, 0.2,
                      {"peek": 1.5, "look_away": 2.0, "cower": 1.0, "nod": 0.3}),
}


@dataclass(frozen=True)
class Perception:
    """What the operator saw at time ``t``: the person in the robot-heading frame (None if untracked)."""

    t: float
    human_local: np.ndarray | None
    robot_velocity: np.ndarray
    robot_mode: str


class ScriptedOperator:
    """One mood's stochastic operator. Call :meth:`act` every 20 ms."""

    def __init__(self, mood: str, capabilities: Capabilities, rng: np.random.Generator,
                 style: OperatorStyle = OperatorStyle()) -> None:
        if mood not in MOODS:
            raise UnknownNameError("mood", mood, MOODS)
        self.mood = mood
        self.policy = POLICIES[mood]
        self.caps = capabilities
        self.rng = rng
        self.style = style
        self._unsupported = np.array([not c.supported for c in capabilities.channels])
        for b in self.policy.behaviors:
            if mood not in behavior(b).moods:
                raise ValueError(f"{mood} operator presses {b}, which the catalog does not give {mood}")
        self.reset()

    def reset(self) -> None:
        self._seen: deque[Perception] = deque()
        self._sticks = np.zeros(len(CHANNEL_NAMES))
        self._noise = np.zeros(len(CHANNEL_NAMES))
        self.mode = "stand"
        self._mode_since = 0.0
        self._cooldown_until = 0.0
        # what the robot executed (take_over): the mode and since when, and the cooldown of its presses
        self._executed_mode = self.mode
        self._executed_since = 0.0
        self._executed_cooldown = 0.0
        self._spin_until = -1.0
        self._spin_dir = 1.0
        self._pause_until = -1.0
        self._last_seen: Perception | None = None
        self._untracked_since: float | None = None
        self._gaze_side = 1.0 if self.rng.random() < 0.5 else -1.0

    # ------------------------------------------------------------------ perception
    def _perceive(self, p: Perception) -> Perception | None:
        """The perception from ``reaction_delay`` ago (the operator reacts late)."""
        self._seen.append(p)
        while len(self._seen) > 1 and self._seen[1].t <= p.t - self.style.reaction_delay:
            self._seen.popleft()
        return self._seen[0] if self._seen[0].t <= p.t - self.style.reaction_delay + 1e-9 else None

    # ------------------------------------------------------------------ acting
    def act(self, t: float, human_local: np.ndarray | None, robot_velocity: np.ndarray, robot_mode: str) -> CommandFrame:
        """The gamepad state at time ``t`` (s)."""
        seen = self._perceive(Perception(t, None if human_local is None else np.asarray(human_local, float),
                                         np.asarray(robot_velocity, float), robot_mode))
        if seen is not None and seen.human_local is not None:
            self._last_seen = seen
            self._untracked_since = None
        elif seen is not None and self._untracked_since is None:
            self._untracked_since = t
        targets = self._targets(t)
        # the thumb: lag, low-passed noise, dead zone
        a = 1.0 - math.exp(-DT / self.style.smoothing)
        self._sticks += a * (targets - self._sticks)
        b = 1.0 - math.exp(-DT / self.style.noise_time)
        self._noise += b * (self.rng.normal(0.0, self.style.noise * math.sqrt(2.0 / b), len(CHANNEL_NAMES)) - self._noise)
        axes = self._sticks + self._noise
        axes = np.clip(axes, LOW, HIGH)
        axes[np.abs(axes) < self.style.dead_zone] = 0.0
        axes[self._unsupported] = 0.0  # channels this robot ignores stay at rest
        beh = self._maybe_behavior(t)
        return CommandFrame(t, axes, self.mode, beh)

    def _norm(self, name: str, physical: float) -> float:
        # at this mood's gait energy: where the robot's top speed grows with energy, the same physical speed
        # is a smaller stick deflection
        return self.caps.channel(name).to_normalized(physical, self.policy.energy)

    def _targets(self, t: float) -> np.ndarray:
        pol = self.policy
        rng = self.rng
        out = np.zeros(len(CHANNEL_NAMES))
        lost = self._untracked_since is not None and t - self._untracked_since > 0.5
        seen = self._last_seen
        if seen is None or lost:
            # nobody to interact with: come to rest, look around slowly
            self._switch("stand", t, rate=2.0)
            out[channel_index("head.yaw")] = 0.6 * math.sin(0.5 * t)
            out[channel_index("head.pitch")] = self._norm("head.pitch", pol.head_pitch)
            return out
        x, y, z = seen.human_local[:3]
        dist = math.hypot(x, y)
        bearing = math.atan2(y, x)
        # -- mode decisions
        fleeing = pol.flee_distance is not None and dist < pol.flee_distance
        if fleeing or (pol.distance is not None and abs(dist - pol.distance) > 0.6):
            self._switch("walk", t, rate=3.0)
        elif self.mode == "walk" and rng.random() < pol.stand_rate * DT:
            self._switch("stand", t)
        elif self.mode == "stand" and pol.distance is None and rng.random() < pol.walk_rate * DT:
            self._switch("walk", t)
        if self.mood == "shy" and self.mode == "walk" and rng.random() < 0.12 * DT:
            self._pause_until = t + rng.uniform(1.0, 3.0)  # shy: stops often
        if t < self._pause_until:
            self._switch("stand", t, rate=5.0)
        # -- head: look at the person, or away
        look_yaw = bearing if pol.gaze >= 0 else bearing + self._gaze_side * (1.0 + 0.3 * math.sin(0.3 * t))
        if pol.gaze < 0 and abs(bearing) > 2.0:
            look_yaw = 0.0
        look_yaw = float(np.clip(look_yaw, -1.3, 1.3))
        look_up = -math.atan2(max(z - 0.6, 0.0), max(dist, 0.3))  # the robot is small: up is negative pitch
        pitch = pol.head_pitch + (0.7 * look_up if pol.gaze > 0 else 0.0)
        out[channel_index("head.yaw")] = self._norm("head.yaw", abs(pol.gaze) * look_yaw)
        out[channel_index("head.pitch")] = self._norm("head.pitch", pitch)
        out[channel_index("head.roll")] = self._norm("head.roll", 0.1 * math.sin(0.7 * t)) if self.mood == "happy" else 0.0
        if self.mode == "stand":
            lean = {"default": 0.05, "happy": 0.0, "sad": 0.12, "angry": -0.05, "shy": 0.1}[self.mood]
            out[channel_index("torso.pitch")] = self._norm("torso.pitch", lean)
            height = {"sad": -0.03, "shy": -0.04}.get(self.mood, 0.0)
            out[channel_index("head.height")] = self._norm("head.height", height)
            return out
        # -- walking: where to go
        out[channel_index("gait.energy")] = pol.energy
        if self.mood == "happy" and t >= self._spin_until and rng.random() < pol.spin_rate * DT:
            self._spin_until = t + rng.uniform(3.0, 6.0)
            self._spin_dir = 1.0 if rng.random() < 0.5 else -1.0
        if t < self._spin_until:  # happy: turns in circles
            out[channel_index("walk.yaw_rate")] = self._norm("walk.yaw_rate", 0.7 * self._spin_dir)
            out[channel_index("walk.vx")] = self._norm("walk.vx", 0.15)
            return out
        if fleeing or pol.face < 0:
            away = bearing + math.pi if bearing < 0 else bearing - math.pi  # heading error to face away
            heading_err = away if (fleeing or pol.face < 0) else bearing
        else:
            heading_err = bearing
        yaw_rate = float(np.clip(1.6 * heading_err, -0.8, 0.8))
        facing = math.cos(heading_err)
        if fleeing:
            speed = pol.max_speed * max(facing, 0.0)
        elif pol.distance is not None:
            speed = float(np.clip(0.8 * (dist - pol.distance), -0.25, pol.max_speed)) * max(facing, 0.0)
            if dist < pol.distance - 0.2 and self.mood != "shy":
                speed = -0.2  # retreat when approached
                yaw_rate = float(np.clip(1.6 * bearing, -0.8, 0.8))
        else:
            speed = 0.0
        # an expert knows the robot: no full speed while turning hard
        speed *= float(np.clip(1.0 - 0.7 * abs(yaw_rate) / 0.8, 0.3, 1.0))
        out[channel_index("walk.vx")] = self._norm("walk.vx", speed)
        out[channel_index("walk.yaw_rate")] = self._norm("walk.yaw_rate", yaw_rate)
        return out

    def _switch(self, mode: str, t: float, rate: float = 1e9) -> None:
        """Press the mode button (after holding a mode at least 1 s; ``rate`` per second once allowed)."""
        if mode == self.mode or t - self._mode_since < 1.0:
            return
        if rate < 1e9 and self.rng.random() >= rate * DT:
            return
        self.mode = mode
        self._mode_since = t

    def take_over(self, axes: np.ndarray, mode: str, t: float, pressed: str | None = None) -> None:
        """Make the commands the robot executed at time ``t`` (s) this operator's own: its sticks are set to
        ``axes`` (normalized, less the operator's current stick noise), its mode to ``mode``, held since the
        *executed* mode last changed, and its button cooldown to that of the behavior presses the robot
        executed (``pressed``: the behavior fired at ``t``, or None). Used to ask the operator what it would
        do from a state another driver (a trained model) brought the robot to: :mod:`autoop.hri.dagger`.

        The operator's own decisions between two take-overs (a mode press or a behavior press that was not
        executed) leave no trace: neither restarts the 1 s mode hold nor the behavior cooldown. Otherwise a
        shadow that keeps wanting to walk while the model stands would keep restarting its own hold and
        never be free to switch in a label window (and likewise for its discarded behavior presses)."""
        axes = np.asarray(axes, dtype=np.float64).reshape(-1)
        if axes.shape != (len(CHANNEL_NAMES),) or not np.isfinite(axes).all():
            raise ValueError(f"take_over: expected {len(CHANNEL_NAMES)} finite normalized channels, got {axes!r}")
        if mode not in ("walk", "stand"):
            raise UnknownNameError("mode", mode, ("walk", "stand"))
        self._sticks = axes - self._noise
        if mode != self._executed_mode:
            self._executed_mode = mode
            self._executed_since = t
        self.mode = mode
        self._mode_since = self._executed_since
        if pressed is not None:
            self._executed_cooldown = t + behavior(pressed).duration + 1.0
        self._cooldown_until = self._executed_cooldown

    def _maybe_behavior(self, t: float) -> str | None:
        if t < self._cooldown_until:
            return None
        for name, per_minute in self.policy.behaviors.items():
            b = behavior(name)
            if self.mode not in b.modes or name not in self.caps.behaviors:
                continue
            if self.rng.random() < per_minute / 60.0 * self.style.behavior_rate * DT:
                self._cooldown_until = t + b.duration + 1.0
                return name
        return None
