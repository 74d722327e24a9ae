"""Tick time of the interactive teleoperation loop (autoop.teleop.session) on one core, per robot, with the
operator driving (the scripted gamepad stream of docs/examples/teleop-session.json) and with the shipped
model driving (shared autonomy, synchronous planning: the plan is made inside the tick that needs it).

A tick = poll the device, map or predict, ``robot.apply``, record the frame, one physics step, the person's
step; the real-time wait is not counted. The loop holds 50 Hz when the p99 tick is under 20 ms. torch runs
on one thread; the session runs as fast as it can (``realtime`` off) so the numbers are compute time. The
load average is printed: the machine may be shared.

    python benchmarks/teleop_loop.py [--seconds 14] [--robots bdx,g1,talos]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "docs" / "examples" / "teleop-session.json"
CHECKPOINT = ROOT / "autoop" / "checkpoints" / "default"
BUDGET_MS = 20.0


def _person(embodiment: str, seed: int):
    import embodiments
    from autoop.hri.human import sample_participants
    from autoop.teleop import SimulatedPerson

    robot = embodiments.make(embodiment)
    volume = robot.scene_config.capture_volume
    robot.close()
    return SimulatedPerson(sample_participants(1, seed)[0], volume, seed)


def measure(embodiment: str, seconds: float, model) -> np.ndarray:
    from autoop.teleop import ScriptedDevice, SessionConfig, run_session
    from autoop.teleop.devices import load_script

    with tempfile.TemporaryDirectory() as tmp:
        cfg = SessionConfig(embodiment=embodiment, mood="happy", seconds=seconds, episode_seconds=seconds)
        # with the model: hold the dead-man throughout and never take over (the model drives every tick)
        events = (load_script(SCRIPT) if model is None else
                  [e for e in load_script(SCRIPT) if e.kind == "axis" and e.name == "left_trigger"][:1])
        report = run_session(Path(tmp) / "ds", cfg, ScriptedDevice(events), _person(embodiment, 0), model=model)
    return np.asarray(report.tick_ms[5:])  # the first ticks warm caches up


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seconds", type=float, default=14.0)
    ap.add_argument("--robots", default="bdx,g1")
    args = ap.parse_args()
    torch.set_num_threads(1)
    from autoop.model import load_checkpoint

    model = load_checkpoint(CHECKPOINT)[0]
    print(f"load average before: {os.getloadavg()[0]:.2f}; torch threads: {torch.get_num_threads()}")
    print(f"| robot | driver | ticks | p50 ms | p99 ms | max ms | 50 Hz (p99 < {BUDGET_MS:g} ms) |")
    print("|---|---|---|---|---|---|---|")
    for robot in args.robots.split(","):
        for name, m in (("operator", None), ("model", model)):
            t = measure(robot, args.seconds, m)
            p50, p99 = np.percentile(t, 50), np.percentile(t, 99)
            print(f"| {robot} | {name} | {len(t)} | {p50:.2f} | {p99:.2f} | {t.max():.1f} | "
                  f"{'yes' if p99 < BUDGET_MS else 'no'} |")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
