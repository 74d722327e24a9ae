"""``autoop play``: you are the participant. You walk the person around the robot with a device (the
keyboard, a gamepad, or a script) while a policy drives the robot: the trained model or the scripted
expert operator (the two policies of :mod:`autoop.eval.rollout`, reused as they are).

One tick (``k``, loop time ``t = k / 50`` s) of :func:`run_play`:

1. the change requests made since the last tick (:class:`PlayControls`: a viewer's controls, or the
   person device's buttons, :data:`DEVICE_BUTTONS`) are applied: a new mood or policy restarts the policy
   (a model's predictor forgets its history), a new robot resets the scene with that robot (a new episode);
   the episode in progress is written first, so every recorded episode has one mood, one policy, one robot;
2. paused: nothing moves and nothing is recorded (the loop still paces, the viewers still draw);
3. the policy's command for the person's head pose (None while the person is outside the capture volume);
   with the dead-man on (``PlayConfig.deadman``) it reaches the robot only while the person device holds it;
4. the frame is recorded (as ``autoop teleop`` records, :mod:`autoop.teleop.session`), one step of
   physics, the person's next pose from the device, and the observers get a
   :class:`~autoop.teleop.session.TickInfo` with the mood, the policy and the model's plan ahead
   (:func:`plan_path`: where the robot would walk if it followed the plan).

Pacing: ``realtime`` sleeps to hold 50 Hz on the wall clock; ``report.tick_ms`` is each tick's compute time
without the sleep (``report.late_ticks``: ticks whose compute overran their 20 ms slot).
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from autoop.data.store import DatasetWriter
from autoop.errors import AutoOpError
from autoop.teleop.bindings import SessionButtons
from autoop.teleop.devices import GamepadState, InputDevice
from autoop.teleop.persons import PersonSource
from autoop.teleop.session import (
    MODEL,
    OPERATOR,
    SessionConfig,
    SessionReport,
    TickInfo,
    _Recorder,
    next_session,
)
from interface import MOODS, yaw_of
from interface.timing import DT

#: ``EpisodeMeta.source`` of an episode recorded by ``autoop play``.
PLAY_SOURCE = "play"
#: Policies ``autoop play`` can drive the robot with.
POLICIES: tuple[str, ...] = ("model", "scripted")
#: Buttons of the person's device that switch live (press edge): button -> what it cycles.
DEVICE_BUTTONS: Mapping[str, str] = {"Y": "mood", "X": "policy", "B": "embodiment", "start": "paused"}


class PlayError(AutoOpError):
    """A play session cannot be set up or a change cannot be made (an unknown mood, robot or policy)."""


@dataclass(frozen=True)
class PlayState:
    """What the session is doing: the mood, the policy, the robot, and whether it is paused."""

    mood: str
    policy: str
    embodiment: str
    paused: bool = False


class PlayControls:
    """Thread-safe change requests for a running play session (a viewer's callbacks run in its own threads).

    :meth:`request` records a change (the last request per field wins); the loop takes them at the next tick
    boundary (:meth:`take`) and publishes what it applied (:meth:`applied`); :meth:`state` reads that.
    Names are checked when requested, so a bad one fails in the caller, not in the loop.
    """

    def __init__(self, state: PlayState, policies: Sequence[str], robots: Sequence[str]) -> None:
        self.moods = tuple(MOODS)
        self.policies = tuple(policies)
        self.robots = tuple(robots)
        self._lock = threading.Lock()
        self._pending: dict[str, Any] = {}
        self._check(state)
        self._state = state
        self._stop = False

    def _check(self, state: PlayState) -> None:
        for value, known, what in ((state.mood, self.moods, "mood"), (state.policy, self.policies, "policy"),
                                   (state.embodiment, self.robots, "robot")):
            if value not in known:
                raise PlayError(f"unknown {what} {value!r}; known here: {', '.join(known)}")

    def request(self, **changes: Any) -> None:
        """Ask for ``mood=``, ``policy=``, ``embodiment=`` and/or ``paused=`` from the next tick on."""
        unknown = set(changes) - {"mood", "policy", "embodiment", "paused"}
        if unknown:
            raise PlayError(f"unknown play control(s) {sorted(unknown)}")
        with self._lock:
            self._check(replace(self._state, **{k: v for k, v in changes.items() if k != "paused"}))
            self._pending.update(changes)

    def cycle(self, what: str) -> None:
        """Request the next mood, policy or robot (in their listed order), or flip ``paused``."""
        with self._lock:
            now = replace(self._state, **self._pending)
        if what == "paused":
            self.request(paused=not now.paused)
            return
        known = {"mood": self.moods, "policy": self.policies, "embodiment": self.robots}[what]
        current = getattr(now, what)
        self.request(**{what: known[(known.index(current) + 1) % len(known)]})

    def stop(self) -> None:
        """Ask the loop to end after the tick in progress (a viewer's Quit)."""
        with self._lock:
            self._stop = True

    @property
    def stopping(self) -> bool:
        with self._lock:
            return self._stop

    def take(self) -> dict[str, Any]:
        """The changes requested since the last call (the loop's side)."""
        with self._lock:
            out, self._pending = self._pending, {}
        return out

    def applied(self, state: PlayState) -> None:
        with self._lock:
            self._state = state

    def state(self) -> PlayState:
        with self._lock:
            return self._state


@dataclass(frozen=True)
class PlayConfig:
    """One play session.

    Attributes:
        embodiment, mood, policy: what starts (all switchable live through :class:`PlayControls`).
        participant: the person's id (``EpisodeMeta.participant``).
        seconds: length on the loop's clock (s, paused time included); None: until Ctrl-C (or a viewer's Quit).
        episode_seconds: length of one recorded episode (s).
        seed: seeds the robot's reset, the scripted operator's style and the model's sampler.
        realtime: pace the loop at 50 Hz on the wall clock.
        deadman: commands reach the robot only while the person device holds the dead-man (left trigger,
            space on the keyboard); False: always.
        split: the recorded episodes' split.
        plan_frames: how many frames of the model's plan ahead the observers get (0: none).
    """

    embodiment: str = "bdx"
    mood: str = "default"
    policy: str = "model"
    participant: str = "live"
    seconds: float | None = None
    episode_seconds: float = 60.0
    seed: int = 0
    realtime: bool = True
    deadman: bool = False
    split: str = "train"
    plan_frames: int = 50

    def __post_init__(self) -> None:
        SessionConfig(embodiment=self.embodiment, mood=self.mood, seconds=self.seconds,
                      episode_seconds=self.episode_seconds, split=self.split)  # the shared checks
        if self.policy not in POLICIES:
            raise PlayError(f"unknown policy {self.policy!r}; known: {', '.join(POLICIES)}")
        if self.plan_frames < 0:
            raise PlayError(f"plan_frames must be >= 0, got {self.plan_frames}")


class TappedDevice:
    """An input device whose last state the loop reads too (the person's device: it walks the person, and its
    buttons switch the session). It reads on the loop's clock (``now``, s, set by the loop each tick), not on
    the caller's: a new person (a robot switch) starts its own clock at 0, the device's time runs on."""

    def __init__(self, device: InputDevice) -> None:
        self.device = device
        self.last = GamepadState()
        self.duration = getattr(device, "duration", None)
        self.now = 0.0

    def poll(self, t: float) -> GamepadState:
        self.last = self.device.poll(self.now)
        return self.last

    def close(self) -> None:
        self.device.close()


def plan_path(axes: np.ndarray, mode: str, root_pose: np.ndarray, channels: Sequence[Any]) -> np.ndarray:
    """Where the robot's root would go following planned commands: ``axes`` ``(M, 10)`` normalized (the
    first three walk.vx, walk.vy, walk.yaw_rate in the robot's heading frame, the last gait.energy), turned
    into m/s and rad/s by the robot's channel maps and integrated at 50 Hz from ``root_pose`` (world). In
    ``stand`` the robot stays. Returns ``(M + 1, 3)`` world points on the ground (z = 0.02 m)."""
    x, y = float(root_pose[0]), float(root_pose[1])
    yaw = float(yaw_of(np.asarray(root_pose[3:7])))
    out = [(x, y)]
    vx_map, vy_map, wz_map = channels[0], channels[1], channels[2]
    for row in axes:
        if mode == "walk":
            energy = float(row[9])
            vx, vy = vx_map.to_physical(float(row[0]), energy), vy_map.to_physical(float(row[1]), energy)
            wz = wz_map.to_physical(float(row[2]), energy)
            c, s = math.cos(yaw), math.sin(yaw)
            x, y = x + DT * (c * vx - s * vy), y + DT * (s * vx + c * vy)
            yaw += DT * wz
        out.append((x, y))
    pts = np.asarray(out, dtype=np.float64)
    return np.column_stack([pts, np.full(len(pts), 0.02)])


PolicyFactory = Callable[[str], Any]


def run_play(cfg: PlayConfig, device: InputDevice, person_factory: Callable[[InputDevice, Any], PersonSource],
             policies: Mapping[str, Any], controls: PlayControls | None = None, *, out: str | Path | None = None,
             observers: Sequence[Callable[[TickInfo], None]] = (), labels: Mapping[str, Any] | None = None
             ) -> SessionReport:
    """Run one play session and return its report (``report.dataset`` is ``""`` without ``out``).

    ``device`` walks the person (and its :data:`DEVICE_BUTTONS` switch the session); ``person_factory(device,
    capture_volume)`` makes the person for a robot's scene (called again when the robot changes: the person
    starts again in front of it). ``policies``: policy name -> a :mod:`autoop.eval.rollout` policy
    (``reset(mood, robot, seed)``, ``act(t, robot_pose, human_pose, obs)``); those absent cannot be switched
    to. ``out``: record into this dataset (appended), as ``autoop teleop`` records. A Ctrl-C ends the session
    after the frames so far are written (``report.interrupted``). The session owns ``device`` and closes it.
    """
    import embodiments

    if cfg.policy not in policies:
        raise PlayError(f"policy {cfg.policy!r} is not available here (have: {', '.join(policies)})")
    tapped = TappedDevice(device)
    buttons = SessionButtons()  # the dead-man of autoop teleop
    if controls is None:
        controls = PlayControls(PlayState(cfg.mood, cfg.policy, cfg.embodiment), tuple(policies),
                                tuple(embodiments.names()))
    seconds = cfg.seconds
    if seconds is None:
        seconds = float(tapped.duration) + 1.0 if tapped.duration is not None else math.inf
    steps = math.inf if math.isinf(seconds) else round(seconds / DT)
    per_episode = max(1, round(cfg.episode_seconds / DT))
    start_pose = np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    state = PlayState(cfg.mood, cfg.policy, cfg.embodiment)
    controls.applied(state)
    robot = None
    writer = None
    try:
        def scene(name: str) -> tuple[Any, Any, PersonSource, np.ndarray]:
            r = embodiments.make(name)
            o = r.reset(cfg.seed, root_pose=start_pose)
            p = person_factory(tapped, r.scene_config.capture_volume)
            h = p.reset()
            r.set_human(h)
            return r, o, p, h

        robot, obs, person, head = scene(state.embodiment)
        policy = policies[state.policy]
        policy.reset(state.mood, robot, cfg.seed)
        if out is not None:
            writer = DatasetWriter(out, robot_type=cfg.embodiment).__enter__()
            session = next_session(writer)
        else:
            session = 0
        report = SessionReport(str(out) if out is not None else "", session)

        def rec_cfg(st: PlayState) -> SessionConfig:
            return SessionConfig(embodiment=st.embodiment, mood=st.mood, operator=f"policy:{st.policy}",
                                 participant=cfg.participant, episode_seconds=cfg.episode_seconds, seed=cfg.seed,
                                 split=cfg.split)

        setup = {**dict(labels or {}), "policy": state.policy, "deadman": cfg.deadman}
        rec = _Recorder(writer, rec_cfg(state), session, setup, False, PLAY_SOURCE) if writer is not None else None

        def write(next_start: int, **kw: Any) -> None:
            if rec is not None and (i := rec.write(next_start, **kw)) is not None:
                report.episodes.append(i)

        last_tracked = head.copy()
        last_buttons: frozenset[str] = frozenset()
        k = 0  # recorded frames (session frame index)
        n = 0  # loop ticks, paused ones included
        finished = False
        wall0 = time.perf_counter()
        try:
            while n < steps and not controls.stopping:
                tick0 = time.perf_counter()
                tapped.now = (n + 1) * DT  # the person's step at the end of this tick reads the device then
                pressed = tapped.last.pressed
                for b in sorted(pressed - last_buttons):
                    if b in DEVICE_BUTTONS:
                        controls.cycle(DEVICE_BUTTONS[b])
                last_buttons = pressed
                changes = controls.take()
                new = replace(state, **changes) if changes else state
                if new != state:
                    if (new.mood, new.policy, new.embodiment) != (state.mood, state.policy, state.embodiment):
                        write(k)
                    if new.embodiment != state.embodiment:
                        robot.close()
                        robot = None
                        robot, obs, person, head = scene(new.embodiment)
                        last_tracked = head.copy()
                    if (new.mood, new.policy, new.embodiment) != (state.mood, state.policy, state.embodiment):
                        policy = policies[new.policy]
                        policy.reset(new.mood, robot, cfg.seed)
                        if rec is not None:
                            rec.cfg = rec_cfg(new)
                            rec.extra = {**rec.extra, "policy": new.policy}
                    state = new
                    controls.applied(state)
                if state.paused:
                    tapped.poll(tapped.now)  # the device's buttons still read (start resumes)
                else:
                    t = k * DT
                    volume = robot.scene_config.capture_volume
                    inside = person.known and volume.contains(head[:2])
                    if inside:
                        last_tracked = head.copy()
                    held = (not cfg.deadman) or buttons.deadman_held(tapped.last)
                    robot_pose = obs.root_pose.copy()
                    frame = policy.act(t, robot_pose, head if inside else None, obs)
                    sent = frame if held else None
                    applied = robot.apply(sent)
                    recorded = sent if sent is not None else applied.frame.replace(t=t, behavior=None)
                    if rec is not None:
                        rec.add(recorded, last_tracked, robot_pose, inside, OPERATOR, sent is None)
                    report.frames += 1
                    report.deadman_frames += int(sent is None)
                    report.model_frames += int(state.policy == "model" and sent is not None)
                    report.operator_frames += int(state.policy != "model" and sent is not None)
                    if recorded.behavior is not None:
                        report.behaviors[recorded.behavior] = report.behaviors.get(recorded.behavior, 0) + 1
                    obs = robot.step()
                    head = person.step(DT, obs.root_pose)
                    robot.set_human(head)
                    path = axes = mode = None
                    predictor = getattr(policy, "predictor", None)
                    if predictor is not None and cfg.plan_frames > 0:
                        axes, mode = predictor.plan_ahead()
                        if axes is not None:
                            axes = axes[:cfg.plan_frames]
                            path = plan_path(axes, mode, obs.root_pose, robot.capabilities().channels)
                    info = TickInfo(k, t, tapped.last, MODEL if state.policy == "model" else OPERATOR, sent is None,
                                    recorded, sent, applied, obs, head, robot, mood=state.mood, policy=state.policy,
                                    plan_path=path, plan_axes=axes, plan_mode=mode,
                                    tick_ms=report.tick_ms[-1] if report.tick_ms else math.nan)
                    for observer in observers:
                        observer(info)
                    k += 1
                    if obs.fallen:
                        report.falls += 1
                        write(k, fell=True)
                        obs = robot.reset(cfg.seed, root_pose=start_pose)
                        robot.set_human(head)
                        policy.reset(state.mood, robot, cfg.seed)
                    elif rec is not None and len(rec) >= per_episode:
                        write(k)
                    report.tick_ms.append(1e3 * (time.perf_counter() - tick0))
                n += 1
                if cfg.realtime:
                    wait = wall0 + n * DT - time.perf_counter()
                    if wait > 0:
                        time.sleep(wait)
                    elif not state.paused:
                        report.late_ticks += 1
            finished = True
        except KeyboardInterrupt:
            report.interrupted = True
        finally:  # Ctrl-C or a crash: the frames so far are written before anything else happens
            write(k, interrupted=not finished)
    finally:
        if writer is not None:
            writer.__exit__(None, None, None)
        if robot is not None:
            robot.close()
        tapped.close()
    return report


def standard_persons(start: tuple[float, float, float] = (2.0, 0.0, math.pi)) -> Callable[[InputDevice, Any],
                                                                                          PersonSource]:
    """The person of ``autoop play``: a :class:`~autoop.teleop.persons.DrivenPerson` walked by the device,
    starting ``start`` = (x m, y m, yaw rad) in the world, 2 m in front of the robot facing it."""
    from autoop.teleop.persons import DrivenPerson

    def make(device: InputDevice, volume: Any) -> PersonSource:
        return DrivenPerson(device, volume, start=start)

    return make


@dataclass
class PlaySetup:
    """A play session ready to run (:meth:`run`): what :func:`run_play` takes."""

    config: PlayConfig
    device: InputDevice
    policies: dict[str, Any]
    controls: PlayControls
    out: Path | None = None
    labels: dict[str, Any] = field(default_factory=dict)

    def run(self, observers: Sequence[Callable[[TickInfo], None]] = ()) -> SessionReport:
        return run_play(self.config, self.device, standard_persons(), self.policies, self.controls, out=self.out,
                        observers=observers, labels=self.labels)

