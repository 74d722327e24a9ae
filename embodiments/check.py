"""``autoop embodiment check``: a fixed probe of an embodiment, in physical units.

Probes, each from a fresh reset (seeded) and one second of standing:
stand; walk forward at 50% and 100% of the vx range (and 100% at full gait.energy); backward at 100%; strafe
both ways; turn both ways; head yaw and pitch sweeps in stand mode; every supported behavior once; walk/stand
switches; the stress_turn sequence; a random command sequence of ``random_seconds`` (60 s by default), named
after its length (``random_60s``, ``random_20s``; ``random`` selects it at any length). Measured velocities are
root velocities in the heading frame averaged over the probe's measurement window (its last half); head angles are measured
relative to the torso.

The ``push`` probe (:func:`run_push_probe`) measures the largest 0.2 s horizontal push the robot survives, in
8 directions of its heading frame (0 deg = forward, 90 deg = left), standing (stand mode, neutral command)
and walking (walk mode, ``walk.vx`` = 0.5). Each trial starts from a fresh seeded reset: 1 s of standing
(plus 2 s of walking for the walking condition), then a constant force on the root body's centre of mass
(:meth:`~embodiments.contract.Embodiment.push`) for the physics substeps that cover 0.2 s, fixed in the
world frame along the chosen direction of the heading at the push's start, then 3 s more of the same
command; it survives if the embodiment's own fall rule has not fired by the end. A bisection over the force
magnitude (between 0 and ``max_fraction`` x body weight, ``steps`` halvings, so the resolution is
``max_fraction / 2**steps`` of the weight) finds the largest push survived.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from embodiments.contract import Embodiment
from interface import CommandFrame, UnknownNameError, ValidationError, behavior, yaw_of
from interface.timing import CONTROL_HZ, DT

Segment = tuple[float, dict[str, float], str, str | None]  # seconds, axes, mode, behavior at its start


@dataclass(frozen=True)
class Probe:
    """A named command schedule; ``measure`` names the physical quantities compared."""

    name: str
    segments: tuple[Segment, ...]
    measure: tuple[str, ...] = ("vx", "vy", "yaw_rate")
    sweep: bool = False  # head probes: error over the whole sweep, not an average
    push: bool = False  # the push probe: run by run_push_probe, not a command schedule


@dataclass
class ProbeResult:
    name: str
    commanded: dict[str, float]
    measured: dict[str, float]
    error: dict[str, float]
    fell: bool
    fall_time: float | None
    assist_mean: float
    assist_peak: float
    realtime_factor: float
    duration: float
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def _sweep(channel: str, seconds: float, amplitude: float = 1.0, steps: int = 60) -> tuple[Segment, ...]:
    out = []
    for k in range(steps):
        v = amplitude * np.sin(2 * np.pi * k / steps)
        out.append((seconds / steps, {channel: float(v)}, "stand", None))
    return tuple(out)


def random_segments(seed: int, seconds: float = 60.0, behaviors: tuple[str, ...] = ()) -> tuple[Segment, ...]:
    """A seeded random command sequence: segments of 1-4 s, mixed channels, mode switches, rare behaviors."""
    rng = np.random.default_rng(seed)
    out: list[Segment] = []
    t = 0.0
    mode = "walk"
    while t < seconds:
        dur = float(min(rng.uniform(1.0, 4.0), seconds - t))
        if rng.random() < 0.25:
            mode = "stand" if mode == "walk" else "walk"
        axes: dict[str, float] = {}
        if mode == "walk":
            axes["walk.vx"] = float(rng.uniform(-1, 1)) if rng.random() < 0.8 else 0.0
            axes["walk.vy"] = float(rng.uniform(-1, 1)) if rng.random() < 0.4 else 0.0
            axes["walk.yaw_rate"] = float(rng.uniform(-1, 1)) if rng.random() < 0.6 else 0.0
            axes["gait.energy"] = float(rng.uniform(0, 1)) if rng.random() < 0.3 else 0.0
        else:
            axes["torso.pitch"] = float(rng.uniform(-1, 1)) if rng.random() < 0.5 else 0.0
            axes["torso.roll"] = float(rng.uniform(-1, 1)) if rng.random() < 0.3 else 0.0
        axes["head.pitch"] = float(rng.uniform(-1, 1))
        axes["head.yaw"] = float(rng.uniform(-1, 1))
        axes["head.height"] = float(rng.uniform(-1, 1)) if rng.random() < 0.3 else 0.0
        beh = None
        allowed = [b for b in behaviors if mode in behavior(b).modes]
        if allowed and rng.random() < 0.12:
            beh = str(rng.choice(allowed))
        out.append((dur, axes, mode, beh))
        t += dur
    return tuple(out)


def with_energy(segments: tuple[Segment, ...], energy: float) -> tuple[Segment, ...]:
    """``segments`` with ``gait.energy`` held at ``energy`` in every walking segment."""
    return tuple((d, {**a, "gait.energy": energy} if m == "walk" else a, m, b) for d, a, m, b in segments)


def stress_turn_segments() -> tuple[Segment, ...]:
    """The motions that used to fell the biped, at full declared ranges, with gait.energy 0 then 1: sustained
    fastest turn while walking fastest (6 s each way), sudden reversals of speed and turn, turning backward,
    turn with strafe, turning in place."""
    out: list[Segment] = []
    for e in (0.0, 1.0):
        out += [(6.0, {"walk.vx": 1.0, "walk.yaw_rate": 1.0, "gait.energy": e}, "walk", None),
                (6.0, {"walk.vx": 1.0, "walk.yaw_rate": -1.0, "gait.energy": e}, "walk", None),
                (3.0, {"walk.vx": -1.0, "walk.yaw_rate": 1.0, "gait.energy": e}, "walk", None),
                (3.0, {"walk.vx": 1.0, "walk.vy": 1.0, "walk.yaw_rate": -1.0, "gait.energy": e}, "walk", None),
                (2.0, {"walk.yaw_rate": 1.0, "gait.energy": e}, "walk", None),
                (2.0, {"walk.vx": 1.0, "walk.yaw_rate": -1.0, "gait.energy": e}, "walk", None)]
        for k in range(6):
            sgn = 1.0 if k % 2 == 0 else -1.0
            out.append((1.5, {"walk.vx": sgn, "walk.vy": sgn, "walk.yaw_rate": -sgn, "gait.energy": e}, "walk", None))
    return tuple(out)


#: ``--probe``/``--skip`` name of the random sequence, whatever its length (:func:`random_probe_name`).
RANDOM = "random"


def random_probe_name(seconds: float) -> str:
    """The random sequence's probe name, after its length: ``random_60s``, ``random_20s``, ``random_7.5s``."""
    return f"random_{seconds:g}s"


def probes(robot: Embodiment, seed: int = 0, random_seconds: float = 60.0) -> list[Probe]:
    caps = robot.capabilities()
    out = [
        Probe("stand", ((4.0, {}, "stand", None),)),
        Probe("forward_50", ((6.0, {"walk.vx": 0.5}, "walk", None),)),
        Probe("forward_100", ((6.0, {"walk.vx": 1.0}, "walk", None),)),
        Probe("forward_energetic", ((6.0, {"walk.vx": 1.0, "gait.energy": 1.0}, "walk", None),)),
        Probe("backward", ((6.0, {"walk.vx": -1.0}, "walk", None),)),
        Probe("strafe_left", ((6.0, {"walk.vy": 1.0}, "walk", None),)),
        Probe("strafe_right", ((6.0, {"walk.vy": -1.0}, "walk", None),)),
        Probe("turn_left", ((6.0, {"walk.yaw_rate": 1.0}, "walk", None),)),
        Probe("turn_right", ((6.0, {"walk.yaw_rate": -1.0}, "walk", None),)),
        Probe("head_yaw_sweep", _sweep("head.yaw", 6.0), measure=("head_yaw",), sweep=True),
        Probe("head_pitch_sweep", _sweep("head.pitch", 6.0), measure=("head_pitch",), sweep=True),
    ]
    for b in caps.behaviors:
        mode = "stand" if "stand" in behavior(b).modes else "walk"
        out.append(Probe(f"behavior_{b}", ((0.02, {}, mode, b), (behavior(b).duration + 1.0, {}, mode, None)),
                         measure=()))
    switches: list[Segment] = []
    for _ in range(3):
        switches += [(2.0, {"walk.vx": 0.5}, "walk", None), (2.0, {}, "stand", None)]
    out.append(Probe("walk_stand_switches", tuple(switches), measure=()))
    out.append(Probe("stress_turn", stress_turn_segments(), measure=()))
    out.append(Probe(random_probe_name(random_seconds), random_segments(seed, random_seconds, caps.behaviors),
                     measure=()))
    out.append(Probe(PUSH, (), measure=(), push=True))
    return out


_PHYS = {"vx": "walk.vx", "vy": "walk.vy", "yaw_rate": "walk.yaw_rate", "head_yaw": "head.yaw",
         "head_pitch": "head.pitch"}


def run_probe(robot: Embodiment, probe: Probe, seed: int = 0,
              on_frame: Callable[[Embodiment], None] | None = None) -> ProbeResult:
    if probe.push:
        raise ValueError("the push probe is run by run_push_probe")
    robot.reset(seed)
    for _ in range(CONTROL_HZ):  # one second of standing
        robot.apply(CommandFrame(robot.observe().t, {}, "stand"))
        robot.step()
        if on_frame:
            on_frame(robot)
    total = sum(s[0] for s in probe.segments)
    measure_from = 0.5 * total
    t = 0.0
    commanded: dict[str, list[float]] = {k: [] for k in probe.measure}
    measured: dict[str, list[float]] = {k: [] for k in probe.measure}
    notes: list[str] = []
    wall = time.perf_counter()
    ticks = 0
    for seconds, axes, mode, beh in probe.segments:
        n = max(1, int(round(seconds / DT)))
        for k in range(n):
            frame = {"axes": axes, "mode": mode, "behavior": beh if k == 0 else None}
            applied = robot.apply(frame)
            if applied.behavior_rejected:
                notes.append(f"behavior {applied.behavior_rejected[0]} not started: {applied.behavior_rejected[1]}")
            obs = robot.step()
            ticks += 1
            if on_frame:
                on_frame(robot)
            t += DT
            if (probe.sweep or t >= measure_from) and probe.measure:
                head = _head_angles(robot)
                for key in probe.measure:
                    commanded[key].append(applied.physical[_PHYS[key]])
                    if key == "vx":
                        measured[key].append(float(obs.velocity[0]))
                    elif key == "vy":
                        measured[key].append(float(obs.velocity[1]))
                    elif key == "yaw_rate":
                        measured[key].append(float(obs.velocity[2]))
                    else:
                        measured[key].append(head[0] if key == "head_yaw" else head[1])
            if obs.fallen:
                break
        if robot.observe().fallen:
            break
    wall = time.perf_counter() - wall
    m = robot.metrics()
    cmd_out, meas_out, err_out = {}, {}, {}
    for key in probe.measure:
        c = np.array(commanded[key])
        v = np.array(measured[key])
        if len(c) == 0:
            continue
        if probe.sweep:
            cmd_out[key] = float(np.max(np.abs(c)))
            meas_out[key] = float(np.max(np.abs(v)))
            err_out[key] = float(np.sqrt(np.mean((v - c) ** 2)))
        else:
            cmd_out[key] = float(np.mean(c))
            meas_out[key] = float(np.mean(v))
            err_out[key] = float(abs(np.mean(v) - np.mean(c)))
    return ProbeResult(
        name=probe.name, commanded=cmd_out, measured=meas_out, error=err_out, fell=m.fell, fall_time=m.fall_time,
        assist_mean=m.assist_mean, assist_peak=m.assist_peak, realtime_factor=ticks * DT / wall if wall else 0.0,
        duration=ticks * DT, notes=sorted(set(notes)),
    )


def _head_angles(robot: Embodiment) -> tuple[float, float]:
    controller = getattr(robot, "controller", None)
    if controller is None:
        return float("nan"), float("nan")
    return controller.head_angles(robot.data)  # type: ignore[attr-defined]


def run_check(robot: Embodiment, seed: int = 0, only: list[str] | None = None, random_seconds: float = 60.0,
              on_frame: Callable[[Embodiment], None] | None = None,
              progress: Callable[[Iterator[Probe]], Iterator[Probe]] | None = None,
              skip: list[str] | None = None, push_options: dict[str, Any] | None = None) -> dict[str, Any]:
    """Every probe (or those named in ``only``, less those in ``skip``); returns the JSON-ready report.

    The push probe's result is the report's ``push`` section (absent when it did not run; ``{"unsupported":
    why}`` on a robot that cannot be pushed), run with ``push_options`` (keyword arguments of
    :func:`run_push_probe`); ``on_frame`` sees every probe but that one (its trials are many and short).
    """
    every = probes(robot, seed, random_seconds)
    known = [p.name for p in every]
    rand = random_probe_name(random_seconds)
    only, skip = ([rand if n == RANDOM else n for n in names] if names is not None else None
                  for names in (only, skip))
    for names in (only, skip):
        unknown = set(names or ()) - set(known)
        if unknown:
            raise UnknownNameError("probe", min(unknown), known)
    selected = [p for p in every if (only is None or p.name in only) and p.name not in (skip or ())]
    if any(p.push for p in selected):
        _check_push_options(**(push_options or {}))  # before the other probes run
    results = []
    push = None
    it: Iterator[Probe] = iter(selected)
    if progress is not None:
        it = progress(it)
    wall = time.perf_counter()
    sim = 0.0
    for p in it:
        if p.push:
            try:
                push = run_push_probe(robot, seed=seed, **(push_options or {}))
            except NotImplementedError as e:  # a robot without Embodiment.push
                push = {"unsupported": str(e)}
            sim += push.get("sim_seconds", 0.0)
            continue
        r = run_probe(robot, p, seed, on_frame)
        results.append(r)
        sim += r.duration + 1.0
    wall = time.perf_counter() - wall
    report = {
        "embodiment": robot.name,
        "seed": seed,
        "realtime_factor": sim / wall if wall else 0.0,
        "probes": [r.to_dict() for r in results],
        "unsupported": robot.capabilities().unsupported_report(),
        "capabilities": robot.capabilities().to_dict(),
    }
    if push is not None:
        report["push"] = push
    return report


# ---------------------------------------------------------------------------------------------- the push probe

PUSH = "push"
#: Push directions, degrees in the robot's heading frame (0 = forward, 90 = left).
PUSH_DIRECTIONS = (0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0)
PUSH_SECONDS = 0.2
#: Condition -> (seconds of the command before the push, after the 1 s of standing; axes; mode).
PUSH_CONDITIONS: dict[str, tuple[float, dict[str, float], str]] = {
    "standing": (0.0, {}, "stand"),
    "walking": (2.0, {"walk.vx": 0.5}, "walk"),
}
PUSH_AFTER = 3.0  # seconds of the same command after the push


class PushTrial(NamedTuple):
    survived: bool
    sim_seconds: float  # simulated, the 1 s of standing included; a trial stops at its fall
    push_seconds: float  # how long the push really lasted (whole physics substeps)


def push_trial(robot: Embodiment, condition: str, force_n: float, direction_deg: float, seed: int = 0,
               seconds: float = PUSH_SECONDS) -> PushTrial:
    """One push trial (see the module docstring) of ``force_n`` newtons towards ``direction_deg``."""
    before, axes, mode = PUSH_CONDITIONS[condition]
    robot.reset(seed)
    schedule = [(1.0, {}, "stand", False), (before, axes, mode, False), (seconds, axes, mode, True),
                (PUSH_AFTER, axes, mode, False)]
    ticks = 0
    pushed = 0.0
    for dur, ax, md, push in schedule:
        n = int(round(dur / DT))
        if push:
            yaw = float(yaw_of(robot.observe().root_pose[3:]))
            a = np.radians(direction_deg) + yaw
            pushed = robot.push(force_n * np.array([np.cos(a), np.sin(a), 0.0]), seconds)
            n = int(np.ceil(seconds / DT - 1e-9))  # the control steps that cover the push
        for _ in range(n):
            robot.apply({"axes": ax, "mode": md})
            obs = robot.step()
            ticks += 1
            if obs.fallen:
                return PushTrial(False, ticks * DT, pushed)
    return PushTrial(True, ticks * DT, pushed)


class PushThreshold(NamedTuple):
    fraction: float  # the largest push survived, fraction of body weight
    saturated: bool  # every trial survived: the threshold is at least ``fraction``, maybe above the range
    trials: int
    sim_seconds: float


def push_threshold(robot: Embodiment, condition: str, direction_deg: float, seed: int = 0,
                   max_fraction: float = 1.0, steps: int = 6, seconds: float = PUSH_SECONDS) -> PushThreshold:
    """The largest push survived in one direction, by bisection over [0, max_fraction] x body weight (the
    unpushed trial is assumed survived, and survival to fall monotonically with the force)."""
    weight = robot.body_weight
    lo, hi = 0.0, float(max_fraction)
    sim = 0.0
    saturated = True
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        ok, s, _ = push_trial(robot, condition, mid * weight, direction_deg, seed, seconds)
        sim += s
        lo, hi = (mid, hi) if ok else (lo, mid)
        saturated = saturated and ok
    return PushThreshold(lo, saturated, steps, sim)


PushJob = tuple[str, float]  # condition, direction (deg)


def _check_push_options(steps: int = 6, max_fraction: float = 1.0, directions: tuple[float, ...] = PUSH_DIRECTIONS,
                        **_: Any) -> None:
    if int(steps) != steps or steps < 1:
        raise ValidationError("push steps", steps, "expected a whole number of bisection steps >= 1")
    if not (np.isfinite(max_fraction) and max_fraction > 0):
        raise ValidationError("push max", max_fraction, "expected a fraction of body weight > 0")
    if len(directions) == 0:
        raise ValidationError("push directions", list(directions), "expected at least one direction")


def run_push_probe(robot: Embodiment, seed: int = 0, directions: tuple[float, ...] = PUSH_DIRECTIONS,
                   steps: int = 6, max_fraction: float = 1.0, seconds: float = PUSH_SECONDS,
                   map_jobs: Callable[[list[PushJob]], list[PushThreshold]] | None = None,
                   ) -> dict[str, Any]:
    """The push probe's report (see the module docstring)::

        {"duration_s": 0.2, "body_weight_n": W, "max_fraction": 1.0, "bisection_steps": 6, "seed": 0,
         "sim_seconds": ..., "trials": ...,
         "standing": {"directions_deg": [...], "force_n": [...], "fraction_of_weight": [...],
                      "impulse_ns": [...], "saturated": [...], "min_fraction": x, "min_direction_deg": d,
                      "fell_unpushed": False, "mode": "stand", "command": {}},
         "walking": {... the same keys, "mode": "walk", "command": {"walk.vx": 0.5}}}

    ``force_n[i]`` is the largest push survived in ``directions_deg[i]`` (N), ``fraction_of_weight[i]`` the
    same over ``body_weight_n`` and ``impulse_ns[i]`` force x ``duration_s`` (N s); ``duration_s`` is the
    physics time the push really lasts (whole substeps). ``saturated[i]``: every trial in that direction
    survived, so the threshold is at least the value given (``max_fraction`` is too low to find it). When
    the robot falls in a condition without any push (``fell_unpushed``), every direction reads 0 and no
    bisection runs; ``trials`` and ``sim_seconds`` count every trial, the two unpushed ones included. ``map_jobs`` runs the
    (condition, direction) bisections elsewhere (e.g. in worker processes, see benchmarks/push_probe.py);
    by default they run here, one after the other, on ``robot``.
    """
    _check_push_options(steps=steps, max_fraction=max_fraction, directions=directions)
    conditions = tuple(PUSH_CONDITIONS)
    weight = float(robot.body_weight)
    sim, trials, duration = 0.0, 0, seconds
    fell_unpushed = {}
    for c in conditions:
        ok, s, duration = push_trial(robot, c, 0.0, 0.0, seed, seconds)
        fell_unpushed[c] = not ok
        sim, trials = sim + s, trials + 1
    jobs = [(c, float(d)) for c in conditions if not fell_unpushed[c] for d in directions]
    if map_jobs is None:
        found = [push_threshold(robot, c, d, seed, max_fraction, steps, seconds) for c, d in jobs]
    else:
        found = map_jobs(jobs)
    by_job = dict(zip(jobs, found))
    out: dict[str, Any] = {"duration_s": duration, "body_weight_n": weight, "max_fraction": float(max_fraction),
                           "bisection_steps": steps, "seed": seed}
    for c in conditions:
        got = [by_job.get((c, float(d))) for d in directions]
        fractions = [float(g.fraction) if g is not None else 0.0 for g in got]
        i = int(np.argmin(fractions))
        section = {
            "directions_deg": [float(d) for d in directions],
            "force_n": [f * weight for f in fractions],
            "fraction_of_weight": fractions,
            "impulse_ns": [f * weight * duration for f in fractions],
            "saturated": [bool(g is not None and g.saturated) for g in got],
            "min_fraction": fractions[i],
            "min_direction_deg": float(directions[i]),
            "fell_unpushed": fell_unpushed[c],
            "mode": PUSH_CONDITIONS[c][2],
            "command": dict(PUSH_CONDITIONS[c][1]),
        }
        out[c] = section
    for g in found:
        sim, trials = sim + g.sim_seconds, trials + g.trials
    out["sim_seconds"] = sim
    out["trials"] = trials
    return out
