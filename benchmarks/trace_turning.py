"""Diagnostic: how a checkpoint and the scripted operator turn relative to the person, tick by tick.

Replays one episode of a dataset on bdx (as ``autoop eval`` does) for the model and for the operator and
prints, every 0.5 s, the bearing of the person from the robot's heading (deg; 0 ahead, +-180 behind), the
walk.yaw_rate command and the mode (w/s). Shows where a closed loop departs from the operator (the sad
operator turns away and stops with the person behind it; docs/model.md, "Fidelity levers").

    python benchmarks/trace_turning.py --checkpoint RUN --data fidelity-v1/training --mood sad [--index 0]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--mood", default="sad")
    ap.add_argument("--index", type=int, default=0, help="which episode of the mood")
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--embodiment", default="bdx")
    args = ap.parse_args()

    import embodiments
    from autoop.data.store import Dataset
    from autoop.eval.rollout import ModelPolicy, ScriptedPolicy, rollout
    from autoop.model import load_checkpoint
    from interface import channel_index, wrap_angle, yaw_of

    torch.set_num_threads(1)
    ds = Dataset.open(args.data)
    chosen = [i for i, e in enumerate(ds.episodes) if e.meta.mood == args.mood][args.index]
    episode = ds.episode(chosen)
    robot = embodiments.make(args.embodiment)
    yaw_rate = channel_index("walk.yaw_rate")
    try:
        for policy in (ModelPolicy(load_checkpoint(args.checkpoint)[0]), ScriptedPolicy()):
            r = rollout(robot, episode, policy, 0, args.seconds)
            d = r.human_poses[:, :2] - r.robot_poses[:, :2]
            bearing = np.degrees(wrap_angle(np.arctan2(d[:, 1], d[:, 0]) - yaw_of(r.robot_poses[:, 3:])))
            print(f"{policy.name}: FAE {np.mean(np.abs(bearing)):.1f} deg; bearing/yaw_rate/mode every 0.5 s")
            print("  ".join(f"{bearing[k]:+4.0f}/{r.axes[k, yaw_rate]:+.2f}/{r.modes[k][0]}"
                            for k in range(0, len(r.axes), 25)))
    finally:
        robot.close()


if __name__ == "__main__":
    main()
