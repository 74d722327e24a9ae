"""Operator populations: several named operators whose reactions differ for the same situation.

The scripted operator (:mod:`autoop.hri.operator`) is close to one function of the person's pose plus
low-passed noise: the same situation gives the same command. Real operators differ, from one another and
from one moment to the next. A :class:`Population` is a set of named :class:`OperatorProfile` s, one drawn per
episode; a :class:`PopulationOperator` drives like the scripted operator of its mood (Table I is kept) but, at
*decision points*, draws one of several discrete reactions with its profile's probabilities:

* ``follow`` (default, happy, shy: the person moves off, farther than the preferred distance + 0.5 m):
  ``follow`` at once or ``wait``: stand and watch for ``wait_seconds``, then follow;
* ``approach_side`` (when a follow starts): swing out to the robot's ``left`` (+yaw rate, +vy) or
  ``right`` (-yaw rate, -vy) for up to 3 s while closing in, then head straight in, so the same person straight ahead gets opposite-signed
  ``walk.yaw_rate`` and ``walk.vy``;
* ``turn_away`` (sad, angry, and a fleeing default or shy: the robot must turn away from a person within
  ~55 deg of its front): turn ``left`` (+yaw) or ``right`` (-yaw), held until it faces away; the scripted
  operator always turns the short way, a function of the person's side;
* ``circle`` (happy, when a circling phase starts): ``ccw`` (+yaw) or ``cw``;
* ``greet`` (default, happy, shy, on arriving at the preferred distance): press a favourite behavior
  ``0.3-1.5 s`` later, or ``none``.

Per-operator habits: reaction delay, stick lag and noise (each episode's :class:`OperatorStyle` is drawn
within +-15 % of the profile's), behavior rate and favourite behaviors (multipliers on the mood's Table I
rates; a mood never gets a behavior its catalog does not give it), walking style (a shift of ``gait.energy``
and a scale on the speed limit).

Frames and units: the person in the robot-heading frame (x ahead, y left), bearings in rad (+ left), yaw
rates in rad/s (+ counter-clockwise), speeds in m/s. Every draw of a population operator (profile, style,
decisions) comes from its own generator, seeded from the episode seed (:func:`decision_rng`), so the default
(``scripted``) collection path and its random streams are untouched.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from autoop.errors import AutoOpError
from autoop.hri.operator import POLICIES, MoodPolicy, OperatorStyle, ScriptedOperator, sample_style
from embodiments.capabilities import Capabilities
from interface import behavior, channel_index, wrap_angle

#: The default operators: one scripted operator per mood, no population (today's data).
SCRIPTED = "scripted"
#: Mixed into the episode seed for a population operator's own generator (issue 18).
DECISION_STREAM = 18

_YAW = channel_index("walk.yaw_rate")
_VY = channel_index("walk.vy")


@dataclass(frozen=True)
class OperatorProfile:
    """One operator's habits and preferences.

    Attributes:
        name: operator id, recorded as the episode's ``meta.operator``.
        description: one line.
        reaction_delay: seconds between seeing and acting (each episode: x U(0.85, 1.15)).
        smoothing: time constant of the sticks following their targets, s (x U(0.85, 1.15)).
        noise: standard deviation of the stick noise, normalized units (x U(0.85, 1.15)).
        behavior_rate: multiplier on every behavior rate of the mood.
        favourites: (behavior, multiplier) pairs on the mood's Table I rates (only where the mood has the
            behavior); the favourite with the largest multiplier a mood has is what ``greet`` presses.
        energy_shift: added to the mood's ``gait.energy`` (clipped to 0-1): + brisker, quicker and longer
            steps; - calmer ones.
        speed_scale: multiplies the mood's forward speed limit (m/s).
        p_left: probability of ``left`` at ``approach_side`` and ``turn_away``.
        p_ccw: probability of ``ccw`` at ``circle``.
        p_follow: probability of ``follow`` (else ``wait``) when the person moves off.
        wait_seconds: (low, high) of a wait, s.
        p_greet: probability of a greeting press on arrival.
    """

    name: str
    description: str
    reaction_delay: float = 0.22
    smoothing: float = 0.18
    noise: float = 0.035
    behavior_rate: float = 1.0
    favourites: tuple[tuple[str, float], ...] = ()
    energy_shift: float = 0.0
    speed_scale: float = 1.0
    p_left: float = 0.5
    p_ccw: float = 0.5
    p_follow: float = 0.5
    wait_seconds: tuple[float, float] = (1.5, 4.0)
    p_greet: float = 0.3

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("an operator profile needs a name")
        for k in ("p_left", "p_ccw", "p_follow", "p_greet"):
            if not 0.0 <= getattr(self, k) <= 1.0:
                raise ValueError(f"{self.name}: {k} must lie in [0, 1], got {getattr(self, k)!r}")
        for k in ("reaction_delay", "smoothing", "noise", "behavior_rate", "speed_scale"):
            if not (getattr(self, k) > 0 and math.isfinite(getattr(self, k))):
                raise ValueError(f"{self.name}: {k} must be a positive number, got {getattr(self, k)!r}")
        lo, hi = self.wait_seconds
        if not 0.0 < lo <= hi:
            raise ValueError(f"{self.name}: wait_seconds must be 0 < low <= high, got {self.wait_seconds!r}")
        for b, m in self.favourites:
            behavior(b)  # an unknown behavior is refused here
            if not m > 0:
                raise ValueError(f"{self.name}: favourite {b} needs a positive multiplier, got {m!r}")

    def policy(self, mood: str) -> MoodPolicy:
        """The mood's Table I policy with this operator's walking style and favourite behaviors."""
        base = POLICIES[mood]
        fav = dict(self.favourites)
        return replace(base, energy=float(np.clip(base.energy + self.energy_shift, 0.0, 1.0)),
                       max_speed=base.max_speed * self.speed_scale,
                       behaviors={b: r * fav.get(b, 1.0) for b, r in base.behaviors.items()})

    def greeting(self, mood: str) -> str | None:
        """The favourite this operator presses on arrival in ``mood`` (None if the mood has none of them)."""
        have = POLICIES[mood].behaviors
        fav = [(m, b) for b, m in self.favourites if b in have]
        return max(fav)[1] if fav else None

    def style(self, rng: np.random.Generator) -> OperatorStyle:
        """This episode's thumb: the profile's delay, lag and noise, each x U(0.85, 1.15)."""
        j = rng.uniform(0.85, 1.15, 3)
        return OperatorStyle(reaction_delay=float(self.reaction_delay * j[0]), smoothing=float(self.smoothing * j[1]),
                             noise=float(self.noise * j[2]), behavior_rate=self.behavior_rate)


@dataclass(frozen=True)
class Population:
    """Named operators, one drawn per episode with ``weights``."""

    name: str
    description: str
    profiles: tuple[OperatorProfile, ...]
    weights: tuple[float, ...] | None = None

    def __post_init__(self) -> None:
        names = [p.name for p in self.profiles]
        if not names or len(set(names)) != len(names):
            raise ValueError(f"population {self.name}: needs distinct operator names, got {names}")
        if self.weights is not None and (len(self.weights) != len(names) or min(self.weights) < 0
                                         or sum(self.weights) <= 0):
            raise ValueError(f"population {self.name}: one non-negative weight per operator, got {self.weights}")

    def draw(self, rng: np.random.Generator) -> OperatorProfile:
        w = np.ones(len(self.profiles)) if self.weights is None else np.asarray(self.weights, float)
        return self.profiles[int(rng.choice(len(self.profiles), p=w / w.sum()))]

    def profile(self, name: str) -> OperatorProfile:
        for p in self.profiles:
            if p.name == name:
                return p
        raise AutoOpError(f"unknown operator {name!r} in population {self.name}; known: "
                          f"{', '.join(p.name for p in self.profiles)}")


PROFILES: tuple[OperatorProfile, ...] = (
    OperatorProfile("op_a", "quick and calm: swings out left, circles counter-clockwise, often waits; long calm "
                    "steps; nods, peeks, dances", reaction_delay=0.17, smoothing=0.14, noise=0.03,
                    favourites=(("nod", 2.5), ("peek", 2.0), ("dance", 2.0), ("sigh", 1.5), ("huff", 1.5)),
                    energy_shift=-0.15, speed_scale=0.85, p_left=0.85, p_ccw=0.85, p_follow=0.35, p_greet=0.5),
    OperatorProfile("op_b", "slow to react and eager: swings out right, circles clockwise, follows at once; brisk "
                    "steps; bows, jumps, shakes its head", reaction_delay=0.28, smoothing=0.22, noise=0.045,
                    behavior_rate=1.2,
                    favourites=(("bow", 2.5), ("jump", 2.0), ("head_shake", 1.5), ("stomp", 1.5), ("cower", 1.5)),
                    energy_shift=0.15, speed_scale=1.15, p_left=0.15, p_ccw=0.15, p_follow=0.9, p_greet=0.4),
    OperatorProfile("op_c", "undecided: either side, either way round, waits or follows as it comes; looks "
                    "around, hops, looks away", reaction_delay=0.22, smoothing=0.18, noise=0.035, behavior_rate=0.9,
                    favourites=(("look_around", 2.0), ("hop", 2.0), ("look_away", 1.5), ("wiggle", 1.5)),
                    p_left=0.5, p_ccw=0.5, p_follow=0.6, p_greet=0.25),
)

POPULATIONS: dict[str, Population] = {p.name: p for p in (
    Population("multimodal", "three operators (op_a, op_b, op_c) whose reactions differ for the same situation: "
               "approach side, turn-away and circling direction, wait or follow, greeting presses, habits", PROFILES),
)}


def operator_kinds() -> tuple[str, ...]:
    """The names ``--operators`` takes: ``scripted`` (the default) and every population."""
    return (SCRIPTED, *POPULATIONS)


def population(name: str) -> Population:
    """The population called ``name``; an unknown name (or ``scripted``, which is none) is an error that
    lists the known ones."""
    try:
        return POPULATIONS[name]
    except KeyError:
        raise AutoOpError(f"unknown operator population {name!r}; known: {', '.join(POPULATIONS)} "
                          f"(or {SCRIPTED}: one scripted operator per mood)") from None


def check_operators(name: str) -> None:
    """Refuse an unknown ``--operators`` value, listing the known ones."""
    if name != SCRIPTED and name not in POPULATIONS:
        raise AutoOpError(f"unknown operators {name!r}; known: {', '.join(operator_kinds())}")


def decision_rng(seed: int) -> np.random.Generator:
    """A population operator's own generator for episode seed ``seed`` (profile, style, decisions)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), DECISION_STREAM]))


@dataclass(frozen=True)
class Decision:
    """One discrete reaction drawn at time ``t`` (s): ``kind`` (follow, approach_side, turn_away, circle,
    greet), ``choice``, and the situation: the person's ``distance`` (m) and ``bearing`` (rad, + left) in the
    robot-heading frame as the operator saw them."""

    t: float
    kind: str
    choice: str
    distance: float
    bearing: float

    def as_dict(self) -> dict:
        return {k: (round(v, 4) if isinstance(v, float) else v) for k, v in asdict(self).items()}


#: Where ``approach_side`` swings out: heading offset (rad) far from the person, ramped to 0 within
#: ``_ARC_RAMP`` m of the arrival distance, and the sidestep speed (m/s) scaled the same way.
_ARC = 0.5
_ARC_RAMP = 0.8
_SIDESTEP = 0.1
#: A swing lasts at most this long (s) after the follow starts; then the operator heads straight in.
_SWING_SECONDS = 3.0
#: A follow starts when the person is this far beyond the preferred distance (m); it ends (arrival) within
#: ``_ARRIVE`` m of it.
_MOVES_OFF = 0.5
_ARRIVE = 0.2
#: ``turn_away`` is drawn when the heading error to "facing away" exceeds this (rad: the person within
#: ~55 deg of the front) and held until it is below ``_TURNED``.
_TURN_FROM = math.pi - 0.95
_TURNED = 0.6


class PopulationOperator(ScriptedOperator):
    """A scripted operator of ``mood`` with ``profile``'s habits and discrete reactions (module docstring).

    ``decisions`` (own generator, :func:`decision_rng`) draws the reactions; ``rng`` is the episode's, as for
    the scripted operator (stick noise, mode and behavior Poisson draws). :attr:`decisions` lists every
    reaction drawn, in order.
    """

    def __init__(self, mood: str, capabilities: Capabilities, rng: np.random.Generator, profile: OperatorProfile,
                 decisions: np.random.Generator, style: OperatorStyle | None = None) -> None:
        self.profile = profile
        self.decision_rng = decisions
        super().__init__(mood, capabilities, rng, style if style is not None else profile.style(decisions))
        self.policy = profile.policy(mood)
        self._greeting = profile.greeting(mood)

    def reset(self) -> None:
        super().reset()
        self.decisions: list[Decision] = []
        self._following = False
        self._follow_since = 0.0
        self._side = 0.0
        self._wait_until = -1.0
        self._waited = False
        self._turn = 0.0
        self._greet_at: float | None = None

    # ------------------------------------------------------------------ decisions
    def _draw(self, t: float, kind: str, p_first: float, choices: tuple[str, str], dist: float,
              bearing: float) -> str:
        choice = choices[0] if self.decision_rng.random() < p_first else choices[1]
        self.decisions.append(Decision(round(t, 4), kind, choice, float(dist), float(bearing)))
        return choice

    def _decide(self, t: float, dist: float, bearing: float) -> None:
        pol, prof = self.policy, self.profile
        if pol.distance is not None:
            waiting = t < self._wait_until
            if not self._following and not waiting and dist > pol.distance + _MOVES_OFF:
                # the person moved off: follow at once, or wait first (a wait that ran out follows)
                if not self._waited and self._draw(t, "follow", prof.p_follow, ("follow", "wait"), dist,
                                                   bearing) == "wait":
                    self._wait_until = t + float(self.decision_rng.uniform(*prof.wait_seconds))
                    self._waited = True
                    return
                self._waited = False
                self._following = True
                self._follow_since = t
                self._side = 1.0 if self._draw(t, "approach_side", prof.p_left, ("left", "right"), dist,
                                               bearing) == "left" else -1.0
            elif self._following and dist < pol.distance + _ARRIVE:
                self._following = False  # arrived
                if self._greeting is not None and self._draw(t, "greet", prof.p_greet, (self._greeting, "none"),
                                                             dist, bearing) != "none":
                    self._greet_at = t + float(self.decision_rng.uniform(0.3, 1.5))
            elif not self._following and dist < pol.distance + _ARRIVE:
                self._wait_until, self._waited = -1.0, False  # the person came back while the operator waited
        away_err = float(wrap_angle(bearing - math.pi))
        turns_away = pol.face < 0 or (pol.flee_distance is not None and dist < pol.flee_distance)
        if self._turn == 0.0 and turns_away and abs(away_err) > _TURN_FROM:
            self._turn = 1.0 if self._draw(t, "turn_away", prof.p_left, ("left", "right"), dist,
                                           bearing) == "left" else -1.0
        elif self._turn != 0.0 and (abs(away_err) < _TURNED or not turns_away):
            self._turn = 0.0

    # ------------------------------------------------------------------ acting
    def _switch(self, mode: str, t: float, rate: float = 1e9) -> None:
        if mode == "walk" and t < self._wait_until:
            return  # waiting: stays in stand, watching
        super()._switch(mode, t, rate)

    def _targets(self, t: float) -> np.ndarray:
        seen = self._last_seen
        lost = self._untracked_since is not None and t - self._untracked_since > 0.5
        situation = None
        if seen is not None and not lost:
            dist, bearing = math.hypot(*seen.human_local[:2]), math.atan2(seen.human_local[1], seen.human_local[0])
            situation = (dist, bearing)
            self._decide(t, dist, bearing)
            if t < self._wait_until:
                self._switch("stand", t)
        spin_before = self._spin_until
        out = super()._targets(t)
        if self._spin_until != spin_before:  # a circle starts: its direction is this operator's decision
            d, b = situation if situation is not None else (float("nan"), float("nan"))
            self._spin_dir = 1.0 if self._draw(t, "circle", self.profile.p_ccw, ("ccw", "cw"), d, b) == "ccw" else -1.0
            out[_YAW] = self._norm("walk.yaw_rate", 0.7 * self._spin_dir)
        if situation is None or self.mode != "walk" or t < self._spin_until:
            return out
        dist, bearing = situation
        if self._turn != 0.0:
            # the heading error to facing away, the way this operator turns (+: left, counter-clockwise)
            err = float(wrap_angle(bearing - math.pi)) % (2.0 * math.pi)
            err = err if self._turn > 0 else err - 2.0 * math.pi
            out[_YAW] = self._norm("walk.yaw_rate", float(np.clip(1.6 * err, -0.8, 0.8)))
        elif self._following and self.policy.distance is not None and t - self._follow_since < _SWING_SECONDS:
            ramp = float(np.clip((dist - self.policy.distance - _ARRIVE) / _ARC_RAMP, 0.0, 1.0))
            yaw = float(np.clip(1.6 * (bearing + self._side * _ARC * ramp), -0.8, 0.8))
            out[_YAW] = self._norm("walk.yaw_rate", yaw)
            out[_VY] = self._norm("walk.vy", self._side * _SIDESTEP * ramp)
        return out

    def _maybe_behavior(self, t: float) -> str | None:
        if self._greet_at is not None and t >= self._greet_at and t >= self._cooldown_until:
            name = self._greeting
            self._greet_at = None
            b = behavior(name)
            if self.mode in b.modes and name in self.caps.behaviors:
                self._cooldown_until = t + b.duration + 1.0
                return name
        return super()._maybe_behavior(t)


def make_operator(operators: str, mood: str, capabilities: Capabilities, rng: np.random.Generator,
                  seed: int) -> PopulationOperator:
    """The operator of an episode with seed ``seed`` drawn from population ``operators`` (its profile and
    style from :func:`decision_rng`)."""
    pop = population(operators)
    decisions = decision_rng(seed)
    profile = pop.draw(decisions)
    return PopulationOperator(mood, capabilities, rng, profile, decisions)


def operator_name(operator: ScriptedOperator) -> str:
    """The id an episode records as its ``meta.operator``: the profile's name for a population's
    operator, ``scripted-<mood>`` for the scripted one."""
    return operator.profile.name if isinstance(operator, PopulationOperator) else f"scripted-{operator.mood}"


def episode_operator(operators: str, mood: str, capabilities: Capabilities, rng: np.random.Generator,
                     seed: int) -> ScriptedOperator:
    """The operator who drives an episode with seed ``seed``: the scripted operator of ``mood`` with a style
    drawn from the episode generator ``rng``, or (``operators`` a population) one of the population's
    operators from :func:`make_operator`. The style is drawn from ``rng`` for both kinds, so the episode
    generator makes the same draws whoever drives (a collection and the benchmark's reference alike)."""
    style = sample_style(rng)
    if operators == SCRIPTED:
        return ScriptedOperator(mood, capabilities, rng, style)
    return make_operator(operators, mood, capabilities, rng, seed)
