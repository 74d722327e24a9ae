"""``autoop embodiment check``: a fixed probe of an embodiment, in physical units.

Probes, each from a fresh reset (seeded) and one second of standing:
stand; walk forward at 50% and 100% of the vx range; backward at 100%; strafe both ways; turn both ways;
head yaw and pitch sweeps in stand mode; every supported behavior once; walk/stand switches; a 60 s random
command sequence. Measured velocities are root velocities in the heading frame averaged over the probe's
measurement window (its last half); head angles are measured relative to the torso.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

import numpy as np

from embodiments.contract import Embodiment
from interface import CommandFrame, UnknownNameError, behavior
from interface.timing import CONTROL_HZ, DT

Segment = tuple[float, dict[str, float], str, str | None]  # seconds, axes, mode, behavior at its start


@dataclass(frozen=True)
class Probe:
    """A named command schedule; ``measure`` names the physical quantities compared."""

    name: str
    segments: tuple[Segment, ...]
    measure: tuple[str, ...] = ("vx", "vy", "yaw_rate")
    sweep: bool = False  # head probes: error over the whole sweep, not an average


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


def probes(robot: Embodiment, seed: int = 0, random_seconds: float = 60.0) -> list[Probe]:
    caps = robot.capabilities()
    out = [
        Probe("stand", ((4.0, {}, "stand", None),)),
        Probe("forward_50", ((6.0, {"walk.vx": 0.5}, "walk", None),)),
        Probe("forward_100", ((6.0, {"walk.vx": 1.0}, "walk", None),)),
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
    out.append(Probe("random_60s", random_segments(seed, random_seconds, caps.behaviors), measure=()))
    return out


_PHYS = {"vx": "walk.vx", "vy": "walk.vy", "yaw_rate": "walk.yaw_rate", "head_yaw": "head.yaw",
         "head_pitch": "head.pitch"}


def run_probe(robot: Embodiment, probe: Probe, seed: int = 0,
              on_frame: Callable[[Embodiment], None] | None = None) -> ProbeResult:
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
              progress: Callable[[Iterator[Probe]], Iterator[Probe]] | None = None) -> dict[str, Any]:
    """Every probe (or those named in ``only``); returns the JSON-ready report."""
    every = probes(robot, seed, random_seconds)
    selected = [p for p in every if only is None or p.name in only]
    if only:
        unknown = set(only) - {p.name for p in every}
        if unknown:
            raise UnknownNameError("probe", sorted(unknown)[0], [p.name for p in every])
    results = []
    it: Iterator[Probe] = iter(selected)
    if progress is not None:
        it = progress(it)
    wall = time.perf_counter()
    sim = 0.0
    for p in it:
        r = run_probe(robot, p, seed, on_frame)
        results.append(r)
        sim += r.duration + 1.0
    wall = time.perf_counter() - wall
    return {
        "embodiment": robot.name,
        "seed": seed,
        "realtime_factor": sim / wall if wall else 0.0,
        "probes": [r.to_dict() for r in results],
        "unsupported": robot.capabilities().unsupported_report(),
        "capabilities": robot.capabilities().to_dict(),
    }

