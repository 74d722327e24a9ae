"""The interactive 50 Hz loop: an operator (or a model, in shared autonomy) drives a simulated robot while a
person moves around it, and every frame is recorded into an AutoOp dataset.

One tick (``k``, session time ``t = k / 50`` s):

1. poll the input device (:mod:`autoop.teleop.devices`); a :class:`KeyboardInterrupt` here (Ctrl-C, or a
   script's ``interrupt``) ends the session with frames ``0..k-1`` recorded;
2. the takeover / hand-back buttons switch the driver (only with a model: :class:`SessionButtons`);
3. the driver's command: the operator's through :class:`~autoop.teleop.mapping.GamepadMapper`, or the
   model's (:class:`~autoop.runtime.StreamingPredictor`; while the operator drives, the predictor follows:
   its history is what the robot got);
4. the dead-man: held, the command goes to the robot (``robot.apply``); released, *no* command does
   (``robot.apply(None)``) and the robot's own safety layer stands it after its dead-man timeout;
5. the frame is recorded: the person's head pose (the last tracked one while untracked), the robot's root
   pose (world frame, before the step), the tracked flag, and the command: the driver's (before the
   safety layer, as a collection records the operator), or on a dead-man frame what the safety layer sent;
6. the observers (``observers``: a viewer, a logger) get a :class:`TickInfo`; then one step of physics
   and the person's next pose.

Recording: the session is cut into episodes of ``episode_seconds``; each is written and committed as soon
as it is complete (:class:`~autoop.data.store.DatasetWriter`, the same append guarantees as a
collection). On Ctrl-C or an exception the episode in progress is written too, up to the last finished
frame, so at most the frame being computed is lost. Rerunning the command appends a new session (its
``meta.extra["teleop"]["session"]`` is one more than the dataset's last). Who drove is in the episode
metadata as frame intervals (:mod:`autoop.data.interventions`). A fall ends the episode (its last
:data:`~autoop.hri.collect.FALL_MARGIN` s cut, as a collection does) and the robot is reset where it began.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from autoop.data.episode import SPLITS, Episode, EpisodeMeta
from autoop.data.interventions import DEADMAN_KEY, INTERVENTIONS_KEY, intervals
from autoop.data.store import DatasetWriter
from autoop.errors import AutoOpError
from autoop.hri.collect import FALL_MARGIN
from autoop.teleop.bindings import SessionButtons
from autoop.teleop.devices import GamepadState, InputDevice
from autoop.teleop.mapping import GamepadMapper
from autoop.teleop.persons import PersonSource
from interface import MOODS, CommandBatch, CommandFrame
from interface.timing import DT

#: Who drives a frame.
OPERATOR, MODEL = "operator", "model"
#: The ``EpisodeMeta.source`` of a teleoperated episode.
SOURCE = "teleop"
#: Seconds a scripted session runs past its script's last event (when no length is given).
SCRIPT_TAIL: float = 1.0


@dataclass(frozen=True)
class SessionConfig:
    """One interactive session.

    Attributes:
        embodiment: registered robot name.
        mood: the mood the operator expresses (and the model, in shared autonomy).
        operator: operator id (``EpisodeMeta.operator``).
        participant: id of the person (``EpisodeMeta.participant``).
        seconds: session length (s); None: a scripted device's last event + :data:`SCRIPT_TAIL`, else until
            Ctrl-C.
        episode_seconds: length of one recorded episode (s); the last one may be shorter.
        seed: seeds the robot's reset and the model's sampler.
        realtime: pace the loop to the wall clock at 50 Hz (a live operator); False runs as fast as it can.
        split: the episodes' split (``train`` or ``test``).
        buttons: the dead-man, takeover and hand-back controls.
        start_driver: who drives first when a model is in the loop (``model`` or ``operator``).
        runtime: options of the model's predictor (:class:`~autoop.runtime.RuntimeConfig` fields).
    """

    embodiment: str = "bdx"
    mood: str = "default"
    operator: str = "operator"
    participant: str = "unknown"
    seconds: float | None = None
    episode_seconds: float = 60.0
    seed: int = 0
    realtime: bool = False
    split: str = "train"
    buttons: SessionButtons = field(default_factory=SessionButtons)
    start_driver: str = MODEL
    runtime: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        import embodiments

        embodiments.get(self.embodiment)
        if self.mood not in MOODS:
            raise AutoOpError(f"unknown mood {self.mood!r}; known: {', '.join(MOODS)}")
        if self.seconds is not None and not (math.isfinite(self.seconds) and self.seconds > 0):
            raise AutoOpError(f"seconds must be a positive number, got {self.seconds!r}")
        if not (math.isfinite(self.episode_seconds) and self.episode_seconds >= DT):
            raise AutoOpError(f"episode_seconds must be at least one frame ({DT} s), got {self.episode_seconds!r}")
        if self.split not in SPLITS:
            raise AutoOpError(f"split must be one of {', '.join(SPLITS)}, got {self.split!r}")
        if self.start_driver not in (OPERATOR, MODEL):
            raise AutoOpError(f"start_driver must be {OPERATOR!r} or {MODEL!r}, got {self.start_driver!r}")


@dataclass(frozen=True)
class TickInfo:
    """What an observer sees after each tick (a viewer draws ``robot``; a logger reads the rest).

    Attributes:
        frame: session frame index; t: its time (s).
        state: the device's state; driver: who drove; deadman_released: no command reached the robot.
        recorded: the command recorded for the frame; sent: what was handed to the robot (None: nothing).
        applied: what the robot did with it (:class:`~embodiments.contract.AppliedCommand`).
        obs: the observation after the step; human_pose: the person's head pose, world frame.
        robot: the adapter (its MuJoCo ``model``/``data`` for a viewer).
        mood: the mood being expressed; policy: what drives in ``autoop play`` (``model`` or ``scripted``;
            None in ``autoop teleop``, where ``driver`` says who drives).
        plan_path: the model's plan ahead as a path on the ground, ``(M, 3)`` world x, y, z (m), from the
            robot's root now (None: no plan, or no model); plan_axes: the same plan's ``(M, 10)`` channels
            (normalized units); plan_mode: its mode.
        tick_ms: the compute time of the previous tick (ms, without the real-time wait; NaN on the first).
    """

    frame: int
    t: float
    state: GamepadState
    driver: str
    deadman_released: bool
    recorded: CommandFrame
    sent: CommandFrame | None
    applied: Any
    obs: Any
    human_pose: np.ndarray
    robot: Any
    mood: str = ""
    policy: str | None = None
    plan_path: np.ndarray | None = None
    plan_axes: np.ndarray | None = None
    plan_mode: str | None = None
    tick_ms: float = float("nan")


Observer = Callable[[TickInfo], None]


@dataclass
class SessionReport:
    """What a session did. ``tick_ms``: compute time of each tick (ms, without the real-time wait)."""

    dataset: str
    session: int
    frames: int = 0
    episodes: list[int] = field(default_factory=list)
    interrupted: bool = False
    falls: int = 0
    takeovers: int = 0
    hand_backs: int = 0
    operator_frames: int = 0
    model_frames: int = 0
    deadman_frames: int = 0
    behaviors: dict[str, int] = field(default_factory=dict)
    dropped_presses: dict[str, int] = field(default_factory=dict)
    tick_ms: list[float] = field(default_factory=list)
    late_ticks: int = 0

    def timing(self) -> dict[str, float]:
        """p50, p99 and max tick compute time (ms)."""
        if not self.tick_ms:
            return {"p50_ms": float("nan"), "p99_ms": float("nan"), "max_ms": float("nan")}
        a = np.asarray(self.tick_ms)
        return {"p50_ms": float(np.percentile(a, 50)), "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max())}

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        del d["tick_ms"]
        d.update(self.timing())
        return d


class _Recorder:
    """The frames of the episode in progress, and writing it."""

    def __init__(self, writer: DatasetWriter, cfg: SessionConfig, session: int, extra: Mapping[str, Any],
                 with_model: bool, source: str = SOURCE) -> None:
        self.writer, self.cfg, self.session, self.extra, self.with_model = writer, cfg, session, extra, with_model
        self.source = source
        self.segment = 0
        self._clear(0)

    def _clear(self, start: int) -> None:
        self.start = start
        self.frames: list[CommandFrame] = []
        self.humans: list[np.ndarray] = []
        self.robots: list[np.ndarray] = []
        self.tracked: list[bool] = []
        self.operator: list[bool] = []
        self.deadman: list[bool] = []

    def add(self, frame: CommandFrame, human: np.ndarray, robot: np.ndarray, tracked: bool, driver: str,
            deadman: bool) -> None:
        self.frames.append(frame)
        self.humans.append(human)
        self.robots.append(robot)
        self.tracked.append(tracked)
        self.operator.append(driver == OPERATOR)
        self.deadman.append(deadman)

    def __len__(self) -> int:
        return len(self.frames)

    def write(self, next_start: int, *, fell: bool = False, interrupted: bool = False) -> int | None:
        """Write the episode (its last FALL_MARGIN s cut after a fall) and start the next at ``next_start``;
        the episode index, or None when no frame was left to write."""
        keep = len(self.frames)
        if fell:
            keep = max(0, keep - round(FALL_MARGIN / DT))
        index = None
        if keep > 0:
            extra: dict[str, Any] = {
                "split": self.cfg.split,
                "teleop": {**self.extra, "session": self.session, "segment": self.segment,
                           "start_frame": self.start, "fell": fell, "interrupted": interrupted},
                DEADMAN_KEY: intervals(self.deadman[:keep]),
            }
            if self.with_model:
                extra[INTERVENTIONS_KEY] = intervals(self.operator[:keep])
            meta = EpisodeMeta(mood=self.cfg.mood, embodiment=self.cfg.embodiment, operator=self.cfg.operator,
                               participant=self.cfg.participant, source=self.source, seed=self.cfg.seed, extra=extra)
            episode = Episode(meta, np.array(self.humans[:keep]), np.array(self.robots[:keep]),
                              np.array(self.tracked[:keep], dtype=bool), CommandBatch.from_frames(self.frames[:keep]))
            index = self.writer.add(episode)
            self.writer.flush()  # committed now: a crash later cannot lose it
            self.segment += 1
        self._clear(next_start)
        return index


def next_session(writer: DatasetWriter) -> int:
    """The session number of a new session in the writer's dataset (1 + the last one recorded, from 1)."""
    last = 0
    for e in writer.committed:
        info = e.meta.extra.get("teleop")
        if isinstance(info, Mapping) and isinstance(info.get("session"), int):
            last = max(last, int(info["session"]))
    return last + 1


def run_session(out: str | Path, cfg: SessionConfig, device: InputDevice, person: PersonSource, *,
                model: Any = None, observers: Sequence[Observer] = (), labels: Mapping[str, Any] | None = None,
                robot_start: np.ndarray | None = None) -> SessionReport:
    """Run one session into the dataset ``out`` (created, or appended to) and return its report.

    ``model``: a :class:`~autoop.model.CommandModel` for shared autonomy (None: the operator drives
    throughout). ``labels``: what to record about the set-up in ``meta.extra["teleop"]`` (device, person
    source, checkpoint). ``robot_start``: the robot's world root pose at reset (default the origin facing
    +x; a replayed person's recording gives its robot's start). A :class:`KeyboardInterrupt` ends the session
    (``report.interrupted``) after the frames so far are written; another exception is raised after that.
    The session owns ``device`` and closes it.
    """
    import embodiments

    seconds = cfg.seconds
    if seconds is None:
        duration = getattr(device, "duration", None)  # a script: its last event, then SCRIPT_TAIL s
        seconds = float(duration) + SCRIPT_TAIL if duration is not None else math.inf
    steps = math.inf if math.isinf(seconds) else round(seconds / DT)
    per_episode = max(1, round(cfg.episode_seconds / DT))
    start_pose = (np.asarray(robot_start, dtype=np.float64) if robot_start is not None
                  else np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]))

    robot = embodiments.make(cfg.embodiment)
    predictor = None
    try:
        obs = robot.reset(cfg.seed, root_pose=start_pose)
        volume = robot.scene_config.capture_volume
        playable = robot.capabilities().behaviors
        head = person.reset()
        robot.set_human(head)
        mapper = GamepadMapper(cfg.mood, playable)
        if model is not None:
            from autoop.runtime import RuntimeConfig, StreamingPredictor

            runtime = {"seed": cfg.seed, "asynchronous": cfg.realtime, **dict(cfg.runtime)}
            predictor = StreamingPredictor(model, cfg.mood, RuntimeConfig(**runtime), playable=playable)
        with DatasetWriter(out, robot_type=cfg.embodiment) as writer:
            session = next_session(writer)
            setup = {"checkpoint": None, **dict(labels or {}), "buttons": asdict(cfg.buttons)}
            rec = _Recorder(writer, cfg, session, setup, model is not None)
            report = SessionReport(str(out), session)
            driver = cfg.start_driver if predictor is not None else OPERATOR
            last_tracked = head.copy()
            last_state = GamepadState()
            last_mode = obs.mode
            released_before = False
            k = 0
            finished = False
            wall0 = time.perf_counter()
            try:
                while k < steps:
                    tick0 = time.perf_counter()
                    t = k * DT
                    state = device.poll(t)  # Ctrl-C here: frames 0..k-1 are recorded
                    if predictor is not None:
                        edges = state.pressed - last_state.pressed
                        if driver == MODEL and cfg.buttons.takeover in edges:
                            driver = OPERATOR
                            mapper.sync(state, last_mode)
                            report.takeovers += 1
                        elif driver == OPERATOR and cfg.buttons.hand_back in edges:
                            driver = MODEL
                            report.hand_backs += 1
                    last_state = state
                    held = cfg.buttons.deadman_held(state)
                    inside = person.known and volume.contains(head[:2])
                    if inside:
                        last_tracked = head.copy()
                    sent: CommandFrame | None = None
                    if driver == OPERATOR:
                        if held and released_before:
                            mapper.sync(state, last_mode)  # resume where the safety layer left the robot
                        if held:
                            tick = mapper.step(t, state)
                            sent = tick.frame
                        else:
                            mapper.sync(state, last_mode)
                    elif held:
                        sent = predictor.step(t, obs.root_pose, head if inside else None)
                    robot_pose = obs.root_pose.copy()
                    applied = robot.apply(sent)
                    recorded = sent if sent is not None else applied.frame.replace(t=t, behavior=None)
                    if predictor is not None and (driver == OPERATOR or sent is None):
                        predictor.follow(t, robot_pose, head if inside else None, recorded)
                    released_before = not held
                    last_mode = recorded.mode
                    rec.add(recorded, last_tracked, robot_pose, inside, driver, sent is None)
                    report.frames += 1
                    report.deadman_frames += int(sent is None)
                    report.operator_frames += int(driver == OPERATOR and sent is not None)
                    report.model_frames += int(driver == MODEL and sent is not None)
                    if recorded.behavior is not None:
                        report.behaviors[recorded.behavior] = report.behaviors.get(recorded.behavior, 0) + 1
                    obs = robot.step()
                    head = person.step(DT, obs.root_pose)
                    robot.set_human(head)
                    for observer in observers:
                        observer(TickInfo(k, t, state, driver, sent is None, recorded, sent, applied, obs, head, robot,
                                          mood=cfg.mood, tick_ms=report.tick_ms[-1] if report.tick_ms else math.nan))
                    k += 1
                    if obs.fallen:
                        report.falls += 1
                        if (i := rec.write(k, fell=True)) is not None:
                            report.episodes.append(i)
                        obs = robot.reset(cfg.seed, root_pose=start_pose)
                        robot.set_human(head)
                        mapper.sync(state, obs.mode)
                        last_mode = obs.mode
                        if predictor is not None:
                            predictor.reset()
                    elif len(rec) >= per_episode and (i := rec.write(k)) is not None:
                        report.episodes.append(i)
                    report.tick_ms.append(1e3 * (time.perf_counter() - tick0))
                    if cfg.realtime:
                        wait = wall0 + k * DT - time.perf_counter()
                        if wait > 0:
                            time.sleep(wait)
                        else:
                            report.late_ticks += 1
                finished = True
            except KeyboardInterrupt:
                report.interrupted = True
            finally:  # Ctrl-C or a crash: the frames so far are written before anything else happens
                if (i := rec.write(k, interrupted=not finished)) is not None:
                    report.episodes.append(i)
        report.dropped_presses = dict(mapper.stats.dropped)
    finally:
        if predictor is not None:
            predictor.close()
        robot.close()
        device.close()
    return report
