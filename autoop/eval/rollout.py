"""Closed-loop rollouts: a recorded human motion replayed in MuJoCo while a policy drives the robot.

The paper's evaluation (Simulation-Based Evaluation): the human head poses of a recorded (test) episode
are replayed in the world frame, the robot starts where it started in the recording, and the policy sees
the human pose relative to the *simulated* robot every 20 ms and drives it through its adapter. Frames where
the recording had the human outside the capture volume are untracked for the policy too (the replayed
pose is the last tracked one, as the recording holds it).

Policies: :class:`ModelPolicy` (a trained model through :class:`autoop.runtime.StreamingPredictor`) and
:class:`ScriptedPolicy` (the scripted expert operator of the episode's mood, the reference).
"""

from __future__ import annotations

import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from autoop.data.episode import Episode
from autoop.eval.metrics import closest_approach, facing_angle_error, mean_squared_derivative, tracking_error
from interface import CommandFrame, quat_from_yaw, to_heading_frame, yaw_of
from interface.timing import DT

if TYPE_CHECKING:  # the contract's types; importing the embodiments package loads MuJoCo and every robot
    from embodiments.contract import Embodiment, Observation


class Policy(Protocol):
    """Something that drives a robot 50 times a second."""

    name: str

    def reset(self, mood: str, robot: Embodiment, seed: int) -> None:
        """Start an episode in ``mood`` on ``robot`` (an :class:`embodiments.Embodiment`); a rollout passes
        :func:`episode_seed` of its evaluation seed and episode."""

    def act(self, t: float, robot_pose: np.ndarray, human_pose: np.ndarray | None, obs: Observation) -> CommandFrame | None:
        """Command for time ``t``: world robot root pose, world human head pose (None: untracked); None
        sends nothing this tick (the robot's safety layer then holds, and after its timeout stands)."""


class ModelPolicy:
    """A trained :class:`~autoop.model.CommandModel` through the streaming runtime."""

    def __init__(self, model: Any, runtime: Any = None, name: str = "model") -> None:
        from autoop.runtime import RuntimeConfig

        self.model = model
        self.runtime = runtime or RuntimeConfig()
        self.name = name
        self.predictor = None

    def reset(self, mood: str, robot: Embodiment, seed: int) -> None:
        from dataclasses import replace

        from autoop.runtime import StreamingPredictor

        self.predictor = StreamingPredictor(self.model, mood, replace(self.runtime, seed=seed),
                                            playable=robot.capabilities().behaviors)

    def act(self, t: float, robot_pose: np.ndarray, human_pose: np.ndarray | None, obs: Observation) -> CommandFrame | None:
        return self.predictor.step(t, robot_pose, human_pose)

    @property
    def batchable(self) -> bool:
        """Whether :func:`rollouts_batched` may batch its plans with others' (a synchronous runtime)."""
        return not self.runtime.asynchronous

    @property
    def stats(self) -> dict[str, Any]:
        return self.predictor.stats.to_dict() if self.predictor else {}


class ScriptedPolicy:
    """The scripted expert operator of :mod:`autoop.hri.operator` (what the recordings were made with), or
    an operator of a population (:mod:`autoop.hri.population`, ``operators="multimodal"``) drawn per reset
    seed as a collection draws one per episode: the reference for a model trained on such a collection."""

    name = "scripted"

    def __init__(self, operators: str = "scripted") -> None:
        from autoop.hri.population import check_operators

        check_operators(operators)
        self.operators = operators

    def reset(self, mood: str, robot: Embodiment, seed: int) -> None:
        from autoop.hri.population import episode_operator

        self.operator = episode_operator(self.operators, mood, robot.capabilities(), np.random.default_rng(seed),
                                         seed)

    def act(self, t: float, robot_pose: np.ndarray, human_pose: np.ndarray | None, obs: Observation) -> CommandFrame:
        local = None if human_pose is None else to_heading_frame(human_pose, robot_pose)
        return self.operator.act(t, local, obs.velocity, obs.mode)

    @property
    def stats(self) -> dict[str, Any]:
        return {}


@dataclass(frozen=True, eq=False)
class Rollout:
    """One closed-loop run.

    Attributes:
        robot_poses, human_poses: ``(T, 7)`` world poses at each control tick (before its command).
        tracked: ``(T,)`` whether the policy saw the human.
        axes: ``(T, 10)`` commands the policy sent (normalized units); modes ``(T,)`` str; behaviors: events.
        fell, fall_time: whether/when (s) the robot fell; the rollout stops there.
        policy_seconds, physics_seconds: wall time spent in the policy and in the simulator.
        policy_stats: the policy's own counters (runtime statistics for a model).
        head_poses: ``(T, 7)`` world pose of the robot's head body (``Observation.head_pose``) at each tick, as
            ``robot_poses``: the executed posture a person sees; None in a rollout cached before it was kept.
    """

    mood: str
    policy: str
    seed: int
    robot_poses: np.ndarray
    human_poses: np.ndarray
    tracked: np.ndarray
    axes: np.ndarray
    modes: tuple[str, ...]
    behaviors: tuple[tuple[float, str], ...]
    fell: bool
    fall_time: float | None
    policy_seconds: float
    physics_seconds: float
    policy_stats: dict[str, Any]
    head_poses: np.ndarray | None = None

    @property
    def seconds(self) -> float:
        return len(self.axes) * DT

    def metrics(self) -> dict[str, float]:
        """FAE (deg), TE (m), MSD (1/s^2), and rates per minute, fractions, timings; ``closest_m``: the
        person's closest approach to the robot root in the ground plane (m; the replayed person is visual
        only and may walk through the robot)."""
        minutes = max(self.seconds / 60.0, 1e-9)
        switches = sum(1 for a, b in zip(self.modes, self.modes[1:]) if a != b)
        return {
            "fae_deg": facing_angle_error(self.robot_poses, self.human_poses),
            "te_m": tracking_error(self.robot_poses, self.human_poses),
            "msd": mean_squared_derivative(self.axes),
            "fell": float(self.fell),
            "behaviors_per_min": len(self.behaviors) / minutes,
            "mode_switches_per_min": switches / minutes,
            "walk_fraction": float(np.mean([m == "walk" for m in self.modes])),
            "closest_m": closest_approach(self.robot_poses, self.human_poses),
            "untracked_fraction": float(np.mean(~self.tracked)),
            "policy_ms_per_tick": 1e3 * self.policy_seconds / max(len(self.axes), 1),
            "real_time_factor": self.seconds / max(self.policy_seconds + self.physics_seconds, 1e-9),
        }


def episode_seed(seed: int, episode: Episode) -> int:
    """The seed a policy is reset with for ``episode`` at evaluation seed ``seed``: drawn from both, so that
    one evaluation seed gives each episode draws of its own (the scripted operator's style and choices, a
    model's diffusion noise and discrete draws), and every policy the same seed on the same episode (paired).

    Seeding every episode's policy with the evaluation seed itself made all of them share one random stream:
    a model's sampled read-out draws its behavior at the same positions of that stream in every episode,
    and at seed 0 no draw of the first minute came above 0.97, so no rollout at seed 0 pressed a behavior
    of probability 3 % (docs/fidelity.md); the scripted operator had one style in every episode.
    """
    motion = np.ascontiguousarray(episode.human_pose[: min(len(episode), 50)], dtype=np.float64)
    key = zlib.crc32(motion.tobytes()) ^ zlib.crc32(str(episode.meta.mood).encode())
    return int(np.random.SeedSequence([int(seed), key, 0xE9]).generate_state(1, dtype=np.uint32)[0])


def start_pose(episode: Episode) -> np.ndarray:
    """The recording's first robot root position and heading, on the ground (z = 0: the adapter stands it).
    For a human-only track that is the pose :func:`autoop.data.human_only.robot_start_pose` wrote at import
    (1.2 m from the person's first tracked pose, facing them)."""
    p = episode.robot_pose[0].astype(np.float64)
    return np.concatenate([[p[0], p[1], 0.0], quat_from_yaw(float(yaw_of(p[3:])))])


class _Run:
    """One closed-loop rollout in progress, a tick at a time (:func:`rollout` runs one, :func:`rollouts_batched`
    several side by side)."""

    def __init__(self, robot: Embodiment, episode: Episode, policy: Policy, seed: int, seconds: float | None,
                 on_tick: Callable[[Embodiment], None] | None = None) -> None:
        self.robot, self.episode, self.policy, self.seed, self.on_tick = robot, episode, policy, seed, on_tick
        self.n = len(episode) if seconds is None else min(len(episode), round(seconds / DT))
        self.obs = robot.reset(seed, root_pose=start_pose(episode))
        policy.reset(episode.meta.mood, robot, episode_seed(seed, episode))
        self.human = episode.human_pose.astype(np.float64)
        self.tracked = episode.human_tracked
        self.k = 0
        self.robot_poses: list[np.ndarray] = []
        self.head_poses: list[np.ndarray] = []
        self.axes: list[np.ndarray] = []
        self.modes: list[str] = []
        self.events: list[tuple[float, str]] = []
        self.t_policy = self.t_physics = 0.0
        self.fell, self.fall_time = False, None

    @property
    def done(self) -> bool:
        return self.fell or self.k >= self.n

    def observe(self) -> tuple[float, np.ndarray, np.ndarray | None, Observation]:
        """Start tick ``k``: place the replayed human; the policy's inputs ``(t, robot pose, human pose or
        None, observation)``."""
        k = self.k
        self.robot.set_human(self.human[k])
        self.robot_poses.append(self.obs.root_pose.copy())
        self.head_poses.append(self.obs.head_pose.copy())
        return k * DT, self.obs.root_pose, self.human[k] if self.tracked[k] else None, self.obs

    def apply(self, frame: CommandFrame | None, policy_seconds: float) -> None:
        """End tick ``k``: send ``frame`` (None: the robot's safety layer decides), step the physics."""
        t0 = time.perf_counter()
        applied = self.robot.apply(frame)
        frame = frame if frame is not None else applied.frame
        self.obs = self.robot.step()
        self.t_physics += time.perf_counter() - t0
        self.t_policy += policy_seconds
        if self.on_tick is not None:
            self.on_tick(self.robot)
        self.axes.append(frame.axes)
        self.modes.append(frame.mode)
        if frame.behavior:
            self.events.append((self.k * DT, frame.behavior))
        self.k += 1
        if self.obs.fallen:
            self.fell, self.fall_time = True, self.k * DT

    def result(self) -> Rollout:
        m = len(self.axes)
        return Rollout(
            mood=self.episode.meta.mood, policy=self.policy.name, seed=self.seed,
            robot_poses=np.array(self.robot_poses), human_poses=self.human[:m].copy(),
            tracked=np.asarray(self.tracked[:m], dtype=bool), axes=np.array(self.axes), modes=tuple(self.modes),
            behaviors=tuple(self.events), fell=self.fell, fall_time=self.fall_time,
            policy_seconds=self.t_policy, physics_seconds=self.t_physics,
            policy_stats=getattr(self.policy, "stats", {}), head_poses=np.array(self.head_poses),
        )


def rollout(robot: Embodiment, episode: Episode, policy: Policy, seed: int, seconds: float | None = None,
            on_tick: Callable[[Embodiment], None] | None = None) -> Rollout:
    """Replay ``episode``'s human motion while ``policy`` drives ``robot`` from the recording's start pose.

    Args:
        robot: an :class:`embodiments.Embodiment` (reset here).
        episode: the recorded episode whose human motion is replayed (its mood is the policy's mood).
        policy: :class:`ModelPolicy`, :class:`ScriptedPolicy` or anything with the :class:`Policy` methods.
        seed: the evaluation seed: seeds the robot's reset, and with the episode the policy's randomness
            (:func:`episode_seed`).
        seconds: stop after this long (None: the whole episode).
        on_tick: called with the robot after every control tick (e.g. a video writer).
    """
    run = _Run(robot, episode, policy, seed, seconds, on_tick)
    _advance(run, batching=False)
    return run.result()


def rollouts_batched(robots: Sequence[Embodiment], episodes: Sequence[Episode], policies: Sequence[Policy],
                     seeds: Sequence[int], seconds: float | None = None) -> list[Rollout]:
    """Several rollouts, each on its own robot, whose model plans are made together: each rollout runs on
    alone until its runtime needs a new plan; when every unfinished rollout waits for one, the plans of all
    synchronous :class:`ModelPolicy` rollouts are made in one batched model call per model and guidance
    weight (:func:`autoop.runtime.plan_together`), and each goes on. Physics is interleaved only at plan
    boundaries (interleaving it every tick cost 20-35 % more physics time on bdx: the robots evict each
    other from the CPU caches). Policies of other kinds run their rollouts to the end alone.

    Each rollout is what :func:`rollout` gives for it alone, to float rounding of the batched GEMMs (which a
    closed loop can amplify over time: results are reproducible for the same grouping). A rollout's
    ``policy_seconds`` holds its own runtime work and an equal share of each batched call it was in.
    """
    from autoop.runtime import plan_together

    if not (len(robots) == len(episodes) == len(policies) == len(seeds)):
        raise ValueError("rollouts_batched: robots, episodes, policies and seeds must have one entry per rollout")
    if len({id(r) for r in robots}) != len(robots):
        raise ValueError("rollouts_batched: every rollout needs its own robot")
    runs = [_Run(r, e, p, s, seconds) for r, e, p, s in zip(robots, episodes, policies, seeds)]
    waiting: dict[int, float] = {}  # id(run) -> policy seconds spent on its current tick so far
    while active := [r for r in runs if not r.done]:
        for r in active:
            if id(r) not in waiting:
                spent = _advance(r, batching=True)
                if spent is not None:
                    waiting[id(r)] = spent
        due: dict[tuple[int, Any], list[_Run]] = {}
        for r in runs:
            if id(r) in waiting:
                due.setdefault((id(r.policy.model), r.policy.runtime.guidance), []).append(r)
        for group in due.values():
            t0 = time.perf_counter()
            plans = plan_together([r.policy.predictor for r in group])
            share = (time.perf_counter() - t0) / len(group)
            for r, plan in zip(group, plans):
                t0 = time.perf_counter()
                frame = r.policy.predictor.end(plan)
                r.apply(frame, waiting.pop(id(r)) + share + time.perf_counter() - t0)
    return [r.result() for r in runs]


def _advance(run: _Run, batching: bool) -> float | None:
    """Tick ``run`` until it ends (None); with ``batching``, stop where its synchronous model runtime needs
    a plan: that tick is left begun (observed, not applied) and the policy seconds spent on it returned."""
    batchable = batching and isinstance(run.policy, ModelPolicy) and run.policy.batchable
    while not run.done:
        inputs = run.observe()
        t0 = time.perf_counter()
        if batchable:
            predictor = run.policy.predictor
            if predictor.begin(*inputs[:3]):
                return time.perf_counter() - t0
            frame = predictor.end(None)
        else:
            frame = run.policy.act(*inputs)
        run.apply(frame, time.perf_counter() - t0)
    return None
