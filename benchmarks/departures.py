"""Where a checkpoint's closed loop departs from the scripted operator's, by situation and channel (issue 16).

Replays episodes of a fidelity set's part (the same human motion, start pose and policy seed for both, as
`autoop fidelity` pairs them) with the checkpoint and with the scripted operator, and pools each policy's
frames per mood into situation bins (:mod:`autoop.eval.departures`: the person's distance x absolute
bearing from the robot's heading). Per mood it prints the FAE gap model - operator split exactly over the
bins (which situations carry it: the model spends more time there, or faces worse there), and per bin the
two policies' time share, walk share and turning toward the person, so a gap can be read as *occupancy*
(the model reaches situations the operator avoids) or *response* (it reacts differently in the same
situation). Then the mean of each command channel, model against operator.

    python benchmarks/departures.py --set FIDELITY_SET --checkpoint RUN [--discrete calibrated --mode-hold 1] \\
        [--part training] [--episodes 4] [--seed 0] [--embodiment bdx] [--json departures.json]

Numbers for docs/model.md; minutes of MuJoCo per run (2 policies x 5 moods x --episodes x 60 s).
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--set", required=True, help="a built fidelity set (autoop fidelity --set)")
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--part", default="training")
    ap.add_argument("--episodes", type=int, default=4, help="episodes per mood (the part's first of each)")
    ap.add_argument("--seed", type=int, default=0, help="evaluation seed")
    ap.add_argument("--embodiment", default="bdx")
    ap.add_argument("--discrete", default=None, choices=("argmax", "sample", "calibrated"))
    ap.add_argument("--mode-hold", type=float, default=None)
    ap.add_argument("--moods", default="default,happy,sad,angry,shy")
    ap.add_argument("--top", type=int, default=4, help="bins printed per mood (largest |FAE gap| first)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    import embodiments
    from autoop.eval.departures import bin_labels, fae_gap_by_bin, profile
    from autoop.eval.evaluate import runtime_config
    from autoop.eval.fidelity_set import open_set
    from autoop.eval.rollout import ModelPolicy, ScriptedPolicy, rollout
    from autoop.model import load_checkpoint
    from interface import CHANNEL_NAMES

    torch.set_num_threads(1)
    fset = open_set(args.set)
    ds = fset.parts[args.part]
    model = load_checkpoint(args.checkpoint)[0]
    runtime = runtime_config(discrete=args.discrete, mode_hold=args.mode_hold)
    robot = embodiments.make(args.embodiment)
    labels = bin_labels()
    out: dict = {"set": str(args.set), "set_hash": fset.set_hash, "part": args.part, "checkpoint": args.checkpoint,
                 "seed": args.seed, "embodiment": args.embodiment, "moods": {}}
    t0 = time.time()
    try:
        for mood, chosen in fset.first_of_each_mood(args.part, args.episodes, args.moods.split(",")).items():
            runs: dict[str, list] = {"model": [], "operator": []}
            for i in chosen:
                episode = ds.episode(i)
                for name, policy in (("model", ModelPolicy(model, runtime)), ("operator", ScriptedPolicy())):
                    r = rollout(robot, episode, policy, args.seed)
                    runs[name].append((r.robot_poses, r.human_poses, r.axes, r.modes))
            pm, po = profile(runs["model"]), profile(runs["operator"])
            gap = fae_gap_by_bin(pm, po)
            out["moods"][mood] = {"episodes": chosen, "model": pm.to_dict(), "operator": po.to_dict(),
                                  "fae_gap_by_bin": [float(g) for g in gap]}
            print(f"\n{mood}: FAE model {pm.fae_deg:.1f}, operator {po.fae_deg:.1f} deg (gap {pm.fae_deg - po.fae_deg:+.1f}; "
                  f"{len(chosen)} episodes, {time.time() - t0:.0f} s)")
            print(f"  {'situation':<22} {'gap deg':>8} {'share m/o':>11} {'walk m/o':>10} {'toward m/o':>12} "
                  f"{'vx m/o':>11}")
            for k in np.argsort(-np.abs(gap))[: args.top]:
                print(f"  {labels[k]:<22} {gap[k]:+8.1f} {pm.share[k]:5.2f}/{po.share[k]:4.2f} "
                      f"{pm.walk[k]:4.2f}/{po.walk[k]:4.2f} {pm.toward[k]:+5.2f}/{po.toward[k]:+5.2f} "
                      f"{pm.vx[k]:+5.2f}/{po.vx[k]:+5.2f}")
            print("  channel means m/o: " + ", ".join(
                f"{c} {a:+.2f}/{b:+.2f}" for c, a, b in zip(CHANNEL_NAMES, pm.channel_mean, po.channel_mean)))
    finally:
        robot.close()
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)
        print(f"\nwrote {args.json}")


if __name__ == "__main__":
    main()
