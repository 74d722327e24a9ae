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
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from autoop.data.episode import Episode
from autoop.eval.metrics import facing_angle_error, mean_squared_derivative, tracking_error
from interface import CommandFrame, quat_from_yaw, to_heading_frame, yaw_of
from interface.timing import DT


class Policy(Protocol):
    """Something that drives a robot 50 times a second."""

    name: str

    def reset(self, mood: str, robot: Any, seed: int) -> None:
        """Start an episode in ``mood`` on ``robot`` (an :class:`embodiments.Embodiment`)."""

    def act(self, t: float, robot_pose: np.ndarray, human_pose: np.ndarray | None, obs: Any) -> CommandFrame | None:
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

    def reset(self, mood: str, robot: Any, seed: int) -> None:
        from dataclasses import replace

        from autoop.runtime import StreamingPredictor

        self.predictor = StreamingPredictor(self.model, mood, replace(self.runtime, seed=seed))

    def act(self, t: float, robot_pose: np.ndarray, human_pose: np.ndarray | None, obs: Any) -> CommandFrame | None:
        return self.predictor.step(t, robot_pose, human_pose)

    @property
    def stats(self) -> dict[str, Any]:
        return self.predictor.stats.to_dict() if self.predictor else {}


class ScriptedPolicy:
    """The scripted expert operator of :mod:`autoop.hri.operator` (what the recordings were made with)."""

    name = "scripted"

    def reset(self, mood: str, robot: Any, seed: int) -> None:
        from autoop.hri.collect import _operator_style
        from autoop.hri.operator import ScriptedOperator

        rng = np.random.default_rng(seed)
        self.operator = ScriptedOperator(mood, robot.capabilities(), rng, _operator_style(rng))

    def act(self, t: float, robot_pose: np.ndarray, human_pose: np.ndarray | None, obs: Any) -> CommandFrame:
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

    @property
    def seconds(self) -> float:
        return len(self.axes) * DT

    def metrics(self) -> dict[str, float]:
        """FAE (deg), TE (m), MSD (1/s^2), and rates per minute, fractions, timings."""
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
            "untracked_fraction": float(np.mean(~self.tracked)),
            "policy_ms_per_tick": 1e3 * self.policy_seconds / max(len(self.axes), 1),
            "real_time_factor": self.seconds / max(self.policy_seconds + self.physics_seconds, 1e-9),
        }


def start_pose(episode: Episode) -> np.ndarray:
    """The recording's first robot root position and heading, on the ground (z = 0: the adapter stands it)."""
    p = episode.robot_pose[0].astype(np.float64)
    return np.concatenate([[p[0], p[1], 0.0], quat_from_yaw(float(yaw_of(p[3:])))])


def rollout(robot: Any, episode: Episode, policy: Policy, seed: int, seconds: float | None = None,
            on_tick: Callable[[Any], None] | None = None) -> Rollout:
    """Replay ``episode``'s human motion while ``policy`` drives ``robot`` from the recording's start pose.

    Args:
        robot: an :class:`embodiments.Embodiment` (reset here).
        episode: the recorded episode whose human motion is replayed (its mood is the policy's mood).
        policy: :class:`ModelPolicy`, :class:`ScriptedPolicy` or anything with the :class:`Policy` methods.
        seed: seeds the robot's reset and the policy's randomness.
        seconds: stop after this long (None: the whole episode).
        on_tick: called with the robot after every control tick (e.g. a video writer).
    """
    n = len(episode) if seconds is None else min(len(episode), round(seconds / DT))
    obs = robot.reset(seed, root_pose=start_pose(episode))
    policy.reset(episode.meta.mood, robot, seed)
    human = episode.human_pose.astype(np.float64)
    tracked = episode.human_tracked
    robot_poses, axes, modes, events = [], [], [], []
    t_policy = t_physics = 0.0
    fell, fall_time = False, None
    for k in range(n):
        t = k * DT
        robot.set_human(human[k])
        robot_poses.append(obs.root_pose.copy())
        t0 = time.perf_counter()
        frame = policy.act(t, obs.root_pose, human[k] if tracked[k] else None, obs)
        t1 = time.perf_counter()
        applied = robot.apply(frame)  # None (an asynchronous runtime with no plan yet): the safety layer decides
        frame = frame if frame is not None else applied.frame
        obs = robot.step()
        t_physics += time.perf_counter() - t1
        t_policy += t1 - t0
        if on_tick is not None:
            on_tick(robot)
        axes.append(frame.axes)
        modes.append(frame.mode)
        if frame.behavior:
            events.append((t, frame.behavior))
        if obs.fallen:
            fell, fall_time = True, (k + 1) * DT
            break
    m = len(axes)
    return Rollout(
        mood=episode.meta.mood, policy=policy.name, seed=seed, robot_poses=np.array(robot_poses),
        human_poses=human[:m].copy(), tracked=np.asarray(tracked[:m], dtype=bool), axes=np.array(axes),
        modes=tuple(modes), behaviors=tuple(events), fell=fell, fall_time=fall_time,
        policy_seconds=t_policy, physics_seconds=t_physics, policy_stats=getattr(policy, "stats", {}),
    )
