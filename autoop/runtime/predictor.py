"""The streaming predictor: a trained :class:`~autoop.model.CommandModel` driving a robot at 50 Hz.

Each tick (every 20 ms) it takes the robot's root pose and the human's head pose (both in the **world
frame**, ``x, y, z, qw, qx, qy, qz``), and returns one validated :class:`interface.CommandFrame`.

- **History.** The model sees the last M frames of the human pose in the heading frame of each frame's own
  robot pose (+ tracked flag) and the last M commands it sent (+ mode flag), exactly as the training
  windows (docs/model.md): a plan for frames ``j..j+N-1`` is made from frames ``j-M..j-1``. Before M frames
  exist the history is padded with the first frame (human) and a neutral stand (commands).
- **Planning.** A new window is sampled every K frames (``replan_every``; default N: execute the whole window,
  as the paper). With K < N the rest of the previous plan is dropped. By default the plan is made in the
  calling thread (deterministic: simulation and evaluation). ``asynchronous=True`` (a robot's 50 Hz loop)
  plans in a background thread, requested a few frames early; :meth:`StreamingPredictor.step` never waits
  for the model: a late plan leaves the current one running to its end, then ``step`` returns None (no
  command), which the robot's safety layer answers with its dead-man stand until plans arrive again.
- **Smoothing.** The paper's Gaussian filter, applied across plan boundaries: the commands already sent and
  the new plan are filtered as one sequence and only the plan's part is kept, so a new window starts where
  the last one left off instead of jumping. ``blend_frames`` L > 0 first shifts the new plan onto the last
  command sent, the shift fading out linearly over its first L frames, so the jump between two plans is
  spread over L + 1 frames instead of being only blurred (docs/model.md, "Plan boundaries").
- **Discrete events.** One behavior and one mode per window. A behavior fires on the window's first frame
  when its probability is at least ``behavior_threshold``; the same behavior does not fire again until its
  clip and the window that predicted it are over (overlapping windows would otherwise re-trigger it), and
  no behavior starts while another is still playing. A behavior the mode does not allow (a stand-only clip
  in a walking window) is dropped, and counted; so is a behavior the robot does not play (``playable``: a
  zero-shot robot's clips are not the training robot's).
- **Lost tracking and bad frames.** ``human_pose=None`` means the human is not tracked: the last tracked pose
  is held with ``tracked = 0``, as the recordings do. A human pose that is NaN, of the wrong shape or with a
  non-unit quaternion is treated as untracked and counted. A bad robot pose reuses the last good one and is
  counted. A plan with non-finite numbers (a broken model) is discarded for a neutral stand, counted, and
  planning is retried on the next tick. Commands are clamped into the channel ranges (counted).
- **Long tracking loss.** After ``untracked_stand_after`` seconds without a tracked human (default 1 s;
  the scripted operator the model imitates comes to rest 0.5 s after losing the person, but a trained model
  need not: the shipped one walked about 40 % of such time, docs/robustness.md), the runtime itself sends
  the safe stand (neutral channels, ``stand`` mode, no behavior; the robot's safety layer ramps to it) and
  drops the current plan; the first tracked frame starts a fresh plan. None leaves the model driving on the
  held pose, as in the paper.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from scipy.ndimage import gaussian_filter1d

from autoop.model import CommandModel
from autoop.model.calibration import mode_read_weights
from autoop.model.calibration import probabilities as _probabilities
from autoop.model.config import DISCRETE, check_frame_count
from autoop.model.diffusion import check_temperature, check_variance
from autoop.model.inputs import human_rows, past_rows
from interface import (
    MODES,
    NEUTRAL,
    POSE_DIM,
    CommandFrame,
    behavior,
    behavior_name,
    check_poses,
    clamp_axes,
    from_heading_frame,
    mood_index,
    quat_from_yaw,
)
from interface.errors import InterfaceError
from interface.timing import DT


@dataclass(frozen=True)
class RuntimeConfig:
    """How the predictor turns windows into a 50 Hz command stream.

    Attributes:
        replan_every: K, frames executed from each plan before the next one (1..N); None = N.
        smoothing_sigma: standard deviation (frames) of the Gaussian filter over sent commands + plan; 0 off.
        blend_frames: L, frames over which a new plan is shifted onto the last command sent (frame j of the
            plan moves by ``(sent - plan[0]) * (L - j) / (L + 1)`` for j < L; before the smoothing); 0 off;
            None (the default): the checkpoint's own (``ModelConfig.blend_frames``).
        sampler_variance: the variance of the sampler's steps, ``"posterior"`` or ``"beta"``
            (:data:`autoop.model.diffusion.SAMPLER_VARIANCES`, docs/model.md "Sampler variance"); None (the
            default): the checkpoint's own (``ModelConfig.sampler_variance``).
        sampler_temperature: the factor on every noise draw of the sampler, the initial one included (1:
            DDPM's sampler; 0: deterministic; docs/model.md "Sampler temperature"); None (the default): the
            checkpoint's own (``ModelConfig.sampler_temperature``).
        behavior_threshold: minimum probability of a behavior class for it to fire.
        guidance: classifier-free guidance weight (None: the model's default).
        seed: seeds the sampler's noise (one generator per predictor).
        asynchronous: plan in a background thread (a real robot's 50 Hz loop): the next plan is requested
            ``lead_frames`` before the current one is due and adopted when it arrives, its first frames (the
            ticks that passed meanwhile) skipped; until then the rest of the current plan runs, and when
            that is spent :meth:`StreamingPredictor.step` returns None (no fresh command: the robot's
            safety layer's dead-man timeout brings it to a stand). False (simulation, evaluation): plan in
            the calling thread, deterministic.
        lead_frames: how early an asynchronous plan is requested (frames).
        untracked_stand_after: seconds of consecutive untracked (or bad) human frames after which the runtime
            sends the safe stand until tracking returns; None: never (the model drives on the held pose).
        discrete: how a window's mode and behavior are read from the heads. ``"argmax"``: the likeliest
            mode; the likeliest behavior class if it is not ``none`` and its probability reaches
            ``behavior_threshold``. ``"sample"``: both drawn from the heads' probabilities calibrated for
            the training's class weights (a head trained with weighted cross-entropy outputs
            ``q_c ~ w_c p_c``; ``p_c ~ q_c / w_c`` is the estimate of the data's own frequency), with a
            generator seeded from ``seed``; ``behavior_threshold`` is not used; with K < N each event's
            probability is scaled by K / N (a window's probabilities are for N frames, a plan is drawn
            every K). ``"calibrated"``: drawn
            the same way from the checkpoint's fitted calibration (``RUN/calibration.json``,
            :mod:`autoop.model.calibration`: a temperature and offsets fitted on operator-labelled windows
            the model did not train on); a checkpoint without one is refused. Debouncing and the mode check
            apply to all three. None (the default): the checkpoint's own (``ModelConfig.discrete``).
        mode_hold: seconds a mode is kept before a plan may switch it (0: a plan may switch it at once;
            None, the default: the checkpoint's own, ``ModelConfig.mode_hold``).
            The scripted operator presses the mode button only after holding a mode 1 s; drawn modes
            (``sample``, ``calibrated``) can flip at every plan, a command pattern no operator sent. A plan
            whose mode would switch inside the hold keeps the current one (counted: ``mode_holds``).
        operator: the operator id to imitate, for a model conditioned on operators
            (``ModelConfig.operators``); None: "any operator" (and the only value an unconditioned model
            takes). An id the model was not conditioned on is refused, naming the ones it was.
    """

    replan_every: int | None = None
    smoothing_sigma: float = 2.0
    blend_frames: int | None = None
    sampler_variance: str | None = None
    sampler_temperature: float | None = None
    behavior_threshold: float = 0.5
    guidance: float | None = None
    seed: int = 0
    asynchronous: bool = False
    lead_frames: int = 5
    untracked_stand_after: float | None = 1.0
    discrete: str | None = None
    mode_hold: float | None = None
    operator: str | None = None

    def __post_init__(self) -> None:
        if self.operator is not None and not (isinstance(self.operator, str) and self.operator):
            raise ValueError(f"runtime operator: expected an operator id or None, got {self.operator!r}")
        if self.mode_hold is not None and not (isinstance(self.mode_hold, (int, float))
                                               and not isinstance(self.mode_hold, bool)
                                               and 0.0 <= self.mode_hold < float("inf")):
            raise ValueError(f"runtime mode_hold: expected >= 0 seconds, got {self.mode_hold!r}")
        if self.discrete is not None and self.discrete not in DISCRETE:
            raise ValueError(f"runtime discrete: expected one of {', '.join(DISCRETE)}, got {self.discrete!r}")
        if self.replan_every is not None and (isinstance(self.replan_every, bool) or self.replan_every < 1):
            raise ValueError(f"runtime replan_every: expected a positive number of frames, got {self.replan_every!r}")
        if self.blend_frames is not None:
            check_frame_count(self.blend_frames, "runtime blend_frames")
        if self.sampler_variance is not None:
            check_variance(self.sampler_variance, "runtime sampler_variance")
        if self.sampler_temperature is not None:
            check_temperature(self.sampler_temperature, "runtime sampler_temperature")
        if not self.smoothing_sigma >= 0:
            raise ValueError(f"runtime smoothing_sigma: expected >= 0 frames, got {self.smoothing_sigma!r}")
        check_frame_count(self.lead_frames, "runtime lead_frames")
        if self.untracked_stand_after is not None and not self.untracked_stand_after >= 0:
            raise ValueError(f"runtime untracked_stand_after: expected >= 0 seconds or None, got "
                             f"{self.untracked_stand_after!r}")
        if not 0.0 < self.behavior_threshold <= 1.0:
            raise ValueError(f"runtime behavior_threshold: expected a probability in (0, 1], got "
                             f"{self.behavior_threshold!r}")


@dataclass
class RuntimeStats:
    """What happened so far (counts are frames unless named otherwise)."""

    ticks: int = 0
    plans: int = 0
    plan_ms: list[float] = field(default_factory=list)
    untracked: int = 0
    bad_human: int = 0
    bad_robot: int = 0
    nonfinite_plans: int = 0
    clamped_values: int = 0
    behaviors: dict[str, int] = field(default_factory=dict)
    behaviors_debounced: int = 0
    behaviors_dropped_for_mode: int = 0
    mode_holds: int = 0
    behaviors_dropped_for_robot: int = 0
    mode_switches: int = 0
    no_command_ticks: int = 0
    late_plans: int = 0
    untracked_stand_ticks: int = 0

    def to_dict(self) -> dict[str, Any]:
        ms = np.asarray(self.plan_ms) if self.plan_ms else np.zeros(1)
        return {
            "ticks": self.ticks, "plans": self.plans,
            "plan_ms_p50": float(np.percentile(ms, 50)), "plan_ms_p99": float(np.percentile(ms, 99)),
            "untracked": self.untracked, "bad_human": self.bad_human, "bad_robot": self.bad_robot,
            "nonfinite_plans": self.nonfinite_plans, "clamped_values": self.clamped_values,
            "behaviors": dict(self.behaviors), "behaviors_debounced": self.behaviors_debounced,
            "behaviors_dropped_for_mode": self.behaviors_dropped_for_mode, "mode_holds": self.mode_holds,
            "behaviors_dropped_for_robot": self.behaviors_dropped_for_robot, "mode_switches": self.mode_switches,
            "no_command_ticks": self.no_command_ticks, "late_plans": self.late_plans,
            "untracked_stand_ticks": self.untracked_stand_ticks,
        }


class StreamingPredictor:
    """Runs a :class:`CommandModel` in closed loop for one mood (see the module docstring).

    Args:
        model: a trained model (put in eval mode here).
        mood: the mood to express (one of ``interface.MOODS``).
        config: :class:`RuntimeConfig`.
        playable: the behaviors the robot plays (its ``capabilities().behaviors``); a behavior the model picks
            outside them is dropped and counted (``behaviors_dropped_for_robot``), as the scripted operator
            never presses one. None: every behavior of the catalog.
    """

    def __init__(self, model: CommandModel, mood: str, config: RuntimeConfig = RuntimeConfig(),
                 playable: Sequence[str] | None = None) -> None:
        self.model = model.eval()
        self.config = config
        self.mood = mood
        self.playable = None if playable is None else frozenset(playable)
        self._mood = torch.tensor([mood_index(mood)], dtype=torch.int64)
        mc = model.config
        row = mc.operator_index(config.operator)  # refuses an operator the model does not know
        self._operator = torch.tensor([row], dtype=torch.int64) if mc.operators else None
        self.past_frames = mc.past_frames
        self.future_frames = mc.future_frames
        k = config.replan_every or self.future_frames
        if k > self.future_frames:
            raise ValueError(f"runtime replan_every: {k} frames is longer than the model's window "
                             f"({self.future_frames} frames)")
        self.replan_every = k
        self._behavior_w = model.behavior_weights.detach().cpu().numpy().astype(np.float64)
        self._mode_w = model.mode_weights.detach().cpu().numpy().astype(np.float64)
        self._switch_w = float(mc.mode_switch_weight)
        #: how this predictor reads the discrete heads: the runtime's choice, else the checkpoint's
        self.discrete = config.discrete or mc.discrete
        self.mode_hold = mc.mode_hold if config.mode_hold is None else float(config.mode_hold)
        #: frames a new plan is blended onto the last command over: the runtime's, else the checkpoint's
        self.blend_frames = mc.blend_frames if config.blend_frames is None else int(config.blend_frames)
        #: the sampler's step variance: the runtime's, else the checkpoint's
        self.sampler_variance = config.sampler_variance or mc.sampler_variance
        #: the factor on the sampler's noise: the runtime's, else the checkpoint's
        self.sampler_temperature = (mc.sampler_temperature if config.sampler_temperature is None
                                    else float(config.sampler_temperature))
        self._calibration = model.calibration
        if self.discrete == "calibrated" and self._calibration is None:
            raise ValueError("runtime discrete 'calibrated': this checkpoint has no calibration.json (fit one with "
                             "`autoop calibrate --checkpoint RUN --windows ROUND.npz`; docs/model.md)")
        self.reset()

    def reset(self) -> None:
        """Forget the history (a new episode); the noise generator restarts from the seed."""
        self._gen = torch.Generator().manual_seed(self.config.seed)
        # the discrete heads' draws: a stream of their own, so the continuous samples are those of argmax
        self._rng = np.random.default_rng([self.config.seed, 0x5EED])
        self._human: deque[np.ndarray] = deque(maxlen=self.past_frames)
        self._past: deque[np.ndarray] = deque(maxlen=self.past_frames)
        self._sent: deque[np.ndarray] = deque(maxlen=max(1, int(np.ceil(4 * self.config.smoothing_sigma))))
        self._last_human_world: np.ndarray | None = None
        self._last_robot: np.ndarray | None = None
        self.close()
        self._plan: np.ndarray | None = None
        self._plan_mode = "stand"
        self._plan_behavior: str | None = None
        self._cursor = 0
        self._tick = 0
        self._future: Future | None = None
        self._requested_at = 0
        self._busy_until = -np.inf  # no behavior starts before this time (s): one is playing
        self._quiet_until: dict[str, float] = {}  # behavior -> no re-trigger before this time (s)
        self._mode = "stand"
        self._mode_tick = 0  # the tick the current mode was first sent
        self._untracked_run = 0  # consecutive ticks without a tracked human
        self._begun: tuple[float, np.ndarray, bool] | None = None  # between begin() and end()
        self.stats = RuntimeStats()

    # ------------------------------------------------------------------------------------------- inputs
    def _robot(self, robot_pose: Any) -> np.ndarray:
        try:
            pose = check_poses(np.asarray(robot_pose, dtype=np.float64).reshape(POSE_DIM), "robot_pose")
            self._last_robot = pose
        except (InterfaceError, ValueError, TypeError):
            self.stats.bad_robot += 1
            if self._last_robot is None:
                raise ValueError(
                    f"robot_pose: the first robot pose must be a finite (7,) world pose x, y, z, qw, qx, qy, qz "
                    f"(got {robot_pose!r}); later bad poses are replaced by the last good one") from None
        return self._last_robot

    def _human_row(self, human_pose: Any, robot: np.ndarray) -> np.ndarray:
        tracked = False
        if human_pose is not None:
            try:
                pose = check_poses(np.asarray(human_pose, dtype=np.float64).reshape(POSE_DIM), "human_pose")
                self._last_human_world = pose
                tracked = True
            except (InterfaceError, ValueError, TypeError):
                self.stats.bad_human += 1
        if not tracked:
            self.stats.untracked += 1
        self._untracked_run = 0 if tracked else self._untracked_run + 1
        held = self._last_human_world
        if held is None:  # never seen: a person 2 m ahead at head height, flagged untracked
            held = from_local_default(robot)
        return human_rows(held, robot, tracked)

    # ---------------------------------------------------------------------------------------- planning
    def _history(self) -> tuple[torch.Tensor, torch.Tensor]:
        human = list(self._human)
        past = list(self._past)
        if not human:  # the first tick: nothing before it, use what is seen now
            human = [self._pending_human]
        m = self.past_frames
        human = [human[0]] * (m - len(human)) + human
        stand = past_rows(NEUTRAL, False)
        past = [stand] * (m - len(past)) + past
        return (torch.from_numpy(np.stack(human))[None], torch.from_numpy(np.stack(past))[None])

    def _sample(self, human: torch.Tensor, past: torch.Tensor, sent: np.ndarray | None) -> _Plan | None:
        """One window from the model, smoothed onto the commands already sent; None if not finite.
        Touches no predictor state but the noise generator (safe in the planning thread)."""
        start = time.perf_counter()
        pred = self.model.predict(human, past, self._mood, generator=self._gen, guidance=self.config.guidance,
                                  operator=self._operator, variance=self.sampler_variance,
                                  temperature=self.sampler_temperature)
        return self._to_plan(pred, 0, sent, 1e3 * (time.perf_counter() - start))

    def _to_plan(self, pred: Any, i: int, sent: np.ndarray | None, ms: float) -> _Plan:
        """Sample ``i`` of a :class:`~autoop.model.Prediction` as this predictor's plan (smoothed onto the
        commands already sent; no commands if they are not finite)."""
        plan = pred.commands[i].numpy().astype(np.float64)
        logits_b = pred.behavior_logits[i].numpy().astype(np.float64)
        logits_m = pred.mode_logits[i].numpy().astype(np.float64)
        if not (np.isfinite(plan).all() and np.isfinite(logits_m).all()):
            return _Plan(None, logits_b, logits_m, ms)
        blend = self.blend_frames
        if blend > 0 and sent is not None and len(sent):
            fade = np.clip((blend - np.arange(len(plan))) / (blend + 1.0), 0.0, None)
            plan = plan + fade[:, None] * (sent[-1] - plan[0])
        sigma = self.config.smoothing_sigma
        if sigma > 0 and sent is not None and len(sent):
            plan = gaussian_filter1d(np.concatenate([sent, plan]), sigma, axis=0, mode="nearest")[len(sent):]
        elif sigma > 0:
            plan = gaussian_filter1d(plan, sigma, axis=0, mode="nearest")
        return _Plan(plan, logits_b, logits_m, ms)

    def _request(self) -> tuple[torch.Tensor, torch.Tensor, np.ndarray | None]:
        human, past = self._history()
        return human, past, (np.stack(self._sent) if self._sent else None)

    def _adopt(self, plan: _Plan, t: float, offset: int = 0) -> None:
        self.stats.plan_ms.append(plan.ms)
        self.stats.plans += 1
        if plan.commands is None:
            self.stats.nonfinite_plans += 1
            self._plan = None  # retry on the next tick; this one sends a neutral stand (or nothing, async)
            return
        self._plan = plan.commands
        self._cursor = offset
        if self.discrete == "sample" or (self.discrete == "calibrated" and not self._calibration.calibrates_mode):
            self._plan_mode = MODES[self._draw(self._per_plan(_probabilities(plan.mode_logits, mode_read_weights(
                self._mode_w, self._mode, self._switch_w)), MODES.index(self._mode)))]
        elif self.discrete == "calibrated":
            self._plan_mode = MODES[self._draw(self._per_plan(self._calibration.mode_probabilities(
                plan.mode_logits, self.mood, self._mode), MODES.index(self._mode)))]
        else:
            self._plan_mode = MODES[int(np.argmax(plan.mode_logits))]
        if self._plan_mode != self._mode and (self._tick - self._mode_tick) * DT < self.mode_hold - 1e-9:
            self._plan_mode = self._mode
            self.stats.mode_holds += 1
        self._plan_behavior = self._pick_behavior(plan.behavior_logits, t)

    def _per_plan(self, p: np.ndarray | None, stay: int) -> np.ndarray | None:
        """Drawn events at the rate of the windows: a head's probabilities are for a window of N frames (a
        behavior among its frames, the mode of most of them), and a plan is drawn every K; with K < N the
        probability of every class but ``stay`` (no behavior, the current mode) is scaled by K / N, so that
        events per second do not grow N / K times with the replanning."""
        if p is None or self.replan_every >= self.future_frames:
            return p
        q = p * (self.replan_every / self.future_frames)
        q[stay] = 0.0
        q[stay] = max(0.0, 1.0 - float(q.sum()))
        return q

    def _draw(self, p: np.ndarray | None) -> int:
        """A class drawn from probabilities ``p`` (class 0 when there are none: no finite logit)."""
        return 0 if p is None else int(self._rng.choice(len(p), p=p))

    def _new_plan(self, t: float) -> None:
        self._adopt(self._sample(*self._request()), t)

    def _plan_async(self, t: float) -> None:
        """Asynchronous planning: request ahead, adopt when due and ready; never wait for the model."""
        k, n = self.replan_every, self.future_frames
        if self._plan is None and self._future is None and self.stats.plans == 0:
            self._new_plan(t)  # the very first plan: nothing to execute meanwhile
            return
        due = self._plan is None or self._cursor >= k
        if self._future is None and (due or self._cursor >= k - self.config.lead_frames):
            if self._executor is None:
                self._executor = ThreadPoolExecutor(max_workers=1, thread_name_prefix="autoop-planner")
            self._requested_at = self._tick
            self._future = self._executor.submit(self._sample, *self._request())
        if self._future is not None and self._future.done() and due:
            plan, self._future = self._future.result(), None
            offset = self._tick - self._requested_at
            if offset >= n:  # arrived after its whole window: useless
                self.stats.late_plans += 1
                self._plan = None
                return
            self._adopt(plan, t, offset)

    def close(self) -> None:
        """Stop the planning thread (asynchronous mode); the predictor can be used again after reset()."""
        ex = getattr(self, "_executor", None)
        if ex is not None:
            ex.shutdown(wait=True, cancel_futures=True)
        self._executor: ThreadPoolExecutor | None = None

    def _pick_behavior(self, logits: np.ndarray, t: float) -> str | None:
        if self.discrete in ("sample", "calibrated"):
            best = self._draw(self._per_plan(_probabilities(logits, self._behavior_w) if self.discrete == "sample"
                                             else self._calibration.behavior_probabilities(logits, self.mood), 0))
            if best == 0:
                return None
        else:
            p = _probabilities(logits)
            if p is None:
                return None
            best = int(np.argmax(p))
            if best == 0 or p[best] < self.config.behavior_threshold:
                return None
        name = behavior_name(best)
        if t < self._busy_until or t < self._quiet_until.get(name, -np.inf):
            self.stats.behaviors_debounced += 1
            return None
        if self._plan_mode not in behavior(name).modes:
            self.stats.behaviors_dropped_for_mode += 1
            return None
        if self.playable is not None and name not in self.playable:
            self.stats.behaviors_dropped_for_robot += 1
            return None
        return name

    # ------------------------------------------------------------------------------------------- viewers
    def plan_ahead(self) -> tuple[np.ndarray | None, str]:
        """What the current plan still holds for the next ticks (a copy, for a viewer): its rows from the one
        the next tick sends on, ``(M, 10)`` normalized axes, and its mode; ``(None, mode)`` without a plan."""
        if self._plan is None or self._cursor >= len(self._plan):
            return None, self._plan_mode
        return np.array(self._plan[self._cursor:], dtype=np.float64), self._plan_mode

    # -------------------------------------------------------------------------------------------- tick
    def step(self, t: float, robot_pose: Any, human_pose: Any | None) -> CommandFrame | None:
        """One 50 Hz tick at time ``t`` (s): world robot root pose, world human head pose or None (lost).

        Returns the command for this tick: validated, clamped into the channel ranges. In asynchronous mode
        it returns None on ticks with no plan left to execute (the model is late): send nothing then, and
        the robot's dead-man timeout engages.
        """
        row, stand = self._read(robot_pose, human_pose)
        if stand:
            return self._untracked_stand(t, row)
        if self.config.asynchronous:
            self._plan_async(t)
        elif self._due():
            self._new_plan(t)
        return self._emit(t, row)

    # ------------------------------------------------------------------- the tick in two halves (batching)
    def begin(self, t: float, robot_pose: Any, human_pose: Any | None) -> bool:
        """First half of a synchronous :meth:`step`: read this tick's poses; True if the tick needs a new
        plan. Then call :meth:`end` with the plan (:func:`plan_together` makes the plans of several
        predictors in one model call), or with None when this returned False."""
        if self.config.asynchronous:
            raise RuntimeError("begin/end split the synchronous step; an asynchronous runtime plans in its own "
                               "thread (use step)")
        if self._begun is not None:
            raise RuntimeError("begin called twice without end")
        row, stand = self._read(robot_pose, human_pose)
        self._begun = (t, row, stand)
        return not stand and self._due()

    def end(self, plan: _Plan | None = None) -> CommandFrame:
        """Second half of a synchronous :meth:`step`: adopt ``plan`` (required when :meth:`begin` asked for
        one) and return this tick's command."""
        if self._begun is None:
            raise RuntimeError("end called without begin")
        (t, row, stand), self._begun = self._begun, None
        if stand:
            return self._untracked_stand(t, row)
        if self._due():
            if plan is None:
                raise ValueError(f"end: the tick at t = {t:.2f} s needs a plan (begin returned True)")
            self._adopt(plan, t)
        elif plan is not None:
            raise ValueError(f"end: the tick at t = {t:.2f} s needs no plan (begin returned False); none is adopted")
        frame = self._emit(t, row)
        assert frame is not None
        return frame

    def follow(self, t: float, robot_pose: Any, human_pose: Any | None, sent: CommandFrame | None) -> None:
        """A tick someone else drove (shared autonomy: the operator took over, or nothing was sent): read the
        poses as :meth:`step` does and record ``sent`` (None: nothing reached the robot) as this tick's
        command, so the model's history is what the robot really got. The current plan is dropped: the first
        tick the model drives again plans afresh from that history. A behavior ``sent`` holds keeps the
        model from starting another while its clip plays."""
        if self._begun is not None:
            raise RuntimeError("follow called between begin and end")
        row, _stand = self._read(robot_pose, human_pose)
        self._plan = None
        self._plan_behavior = None
        if self._future is not None:  # an asynchronous plan made from the model's own history: stale
            self._future.cancel()
            self._future = None
        if sent is not None and sent.behavior is not None:
            duration = behavior(sent.behavior).duration
            self._busy_until = t + duration
            self._quiet_until[sent.behavior] = t + max(duration, self.future_frames * DT)
        self._finish(row, sent)

    def _read(self, robot_pose: Any, human_pose: Any | None) -> tuple[np.ndarray, bool]:
        """This tick's human row, and whether the human has been lost long enough for the safe stand."""
        robot = self._robot(robot_pose)
        row = self._human_row(human_pose, robot)
        self._pending_human = row
        after = self.config.untracked_stand_after
        return row, after is not None and self._untracked_run * DT > after + 1e-9

    def _due(self) -> bool:
        """Whether a synchronous runtime plans on this tick."""
        return self._plan is None or self._cursor >= self.replan_every

    def _emit(self, t: float, row: np.ndarray) -> CommandFrame | None:
        """The command of this tick from the current plan (a neutral stand without one)."""
        behavior_now = None
        if self._plan is None or self._cursor >= len(self._plan):
            if self.config.asynchronous and self.stats.plans > 0:
                self._plan = None
                self.stats.no_command_ticks += 1
                return self._finish(row, None)
            axes, mode = NEUTRAL.copy(), "stand"
        else:
            axes, mode = self._plan[self._cursor], self._plan_mode
            if self._plan_behavior is not None:
                behavior_now, self._plan_behavior = self._plan_behavior, None  # fires on its first frame
                duration = behavior(behavior_now).duration
                self._busy_until = t + duration
                self._quiet_until[behavior_now] = t + max(duration, self.future_frames * DT)
                self.stats.behaviors[behavior_now] = self.stats.behaviors.get(behavior_now, 0) + 1
            self._cursor += 1
        values, report = clamp_axes(axes)
        self.stats.clamped_values += report.total
        return self._finish(row, CommandFrame(t, values, mode, behavior_now))

    def _finish(self, row: np.ndarray, frame: CommandFrame | None) -> CommandFrame | None:
        """End a tick: count a mode switch, record the human row and what was sent, advance the tick."""
        if frame is not None and frame.mode != self._mode:
            self.stats.mode_switches += 1
            self._mode = frame.mode
            self._mode_tick = self._tick
        self._history_append(row, frame)
        self.stats.ticks += 1
        self._tick += 1
        return frame

    def _untracked_stand(self, t: float, row: np.ndarray) -> CommandFrame:
        """The safe stand while the human has been lost too long; the plan is dropped (a fresh one starts
        when tracking returns) and a finished asynchronous plan, made meanwhile, is discarded."""
        self._plan = None
        if self._future is not None and self._future.done():
            self._future = None
        self.stats.untracked_stand_ticks += 1
        return self._finish(row, CommandFrame(t, NEUTRAL, "stand"))

    def _history_append(self, row: np.ndarray, frame: CommandFrame | None) -> None:
        """This tick's human row and the command actually sent (a neutral stand when none was)."""
        axes = NEUTRAL if frame is None else frame.axes
        self._human.append(row)
        self._past.append(past_rows(axes, frame is not None and frame.mode == "walk"))
        self._sent.append(np.array(axes, dtype=np.float64))


@dataclass(frozen=True)
class _Plan:
    """A sampled window: smoothed commands ``(N, 10)`` (None if the model gave non-finite numbers), the
    behavior and mode logits, and the model's wall time (ms)."""

    commands: np.ndarray | None
    behavior_logits: np.ndarray
    mode_logits: np.ndarray
    ms: float


def from_local_default(robot: np.ndarray) -> np.ndarray:
    """World pose of a stand-in person 2 m ahead of the robot at 1.7 m, facing it (before any tracking)."""
    local = np.concatenate([[2.0, 0.0, 1.7], quat_from_yaw(np.pi)])
    return from_heading_frame(local, robot)


def plan_together(predictors: Sequence[StreamingPredictor]) -> list[_Plan]:
    """The plans of several synchronous predictors (whose :meth:`~StreamingPredictor.begin` asked for one)
    in one batched model call; pass ``plans[i]`` to ``predictors[i].end``.

    They must share one model, one guidance weight, one sampler variance and temperature; moods may differ. Each sample draws its noise from
    its own predictor's generator, so the plans equal what each predictor would make alone (to float
    rounding of the batched GEMMs). Each plan's ``ms`` is the whole call's wall time.
    """
    if not predictors:
        return []
    first = predictors[0]
    model, guidance, variance = first.model, first.config.guidance, first.sampler_variance
    temperature = first.sampler_temperature
    for p in predictors:
        if (p.model is not model or p.config.guidance != guidance or p.sampler_variance != variance
                or p.sampler_temperature != temperature):
            raise ValueError("plan_together: the predictors must share one model, one guidance weight, one "
                             "sampler variance and one sampler temperature")
    requests = [p._request() for p in predictors]
    human = torch.cat([r[0] for r in requests])
    past = torch.cat([r[1] for r in requests])
    mood = torch.cat([p._mood for p in predictors])
    operator = torch.cat([p._operator for p in predictors]) if model.config.operators else None
    start = time.perf_counter()
    pred = model.predict(human, past, mood, generator=[p._gen for p in predictors], guidance=guidance,
                         operator=operator, variance=variance, temperature=temperature)
    ms = 1e3 * (time.perf_counter() - start)
    return [p._to_plan(pred, i, r[2], ms) for i, (p, r) in enumerate(zip(predictors, requests))]
