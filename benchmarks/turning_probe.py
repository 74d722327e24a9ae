"""Diagnostic: which way does a checkpoint turn for a person at a given bearing, per mood?

* Static probe: a person 2 m away at a fixed bearing (deg; + left), standing still for the M past frames,
  neutral past commands with the walk flag; the mean over 16 samples of the predicted walk.yaw_rate
  (+ turns left). The default operator turns toward the person, sad and angry turn away.
* With ``--windows`` (a DAgger round, ``autoop data dagger``): on up to 200 tracked windows of ``--mood`` per
  bearing band, the operator's label and the model's prediction of the last frame's walk.yaw_rate: whether
  the model fits what the operator would do in the states it visits (docs/model.md, "Fidelity levers").

    python benchmarks/turning_probe.py --checkpoint RUN [--windows round1.npz --mood sad]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

BEARINGS = (-150, -90, -45, -10, 10, 45, 90, 150)
BANDS = ((-90, -45), (-45, 0), (0, 45), (45, 90))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--windows", default=None, help="a DAgger round's window file")
    ap.add_argument("--mood", default="sad", help="mood of the windows to fit")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from autoop.hri.dagger import load_windows
    from autoop.model import load_checkpoint
    from autoop.model.inputs import human_rows, past_rows
    from interface import NEUTRAL, channel_index, mood_index, quat_from_yaw

    torch.set_num_threads(1)
    model = load_checkpoint(args.checkpoint)[0].eval()
    m = model.config.past_frames
    yr = channel_index("walk.yaw_rate")
    gen = torch.Generator().manual_seed(args.seed)
    robot = np.array([0.0, 0.0, 0.3, *quat_from_yaw(0.0)])
    past = torch.from_numpy(np.repeat(past_rows(NEUTRAL, True)[None], m, 0))[None].repeat(16, 1, 1)
    print("static probe, walk.yaw_rate at bearing (deg):", "  ".join(f"{b:+5d}" for b in BEARINGS))
    for mood in ("default", "sad", "angry"):
        cells = []
        for b in BEARINGS:
            a = np.radians(b)
            head = np.array([2 * np.cos(a), 2 * np.sin(a), 1.7, *quat_from_yaw(a + np.pi)])
            human = torch.from_numpy(np.repeat(human_rows(head, robot, True)[None], m, 0))[None].repeat(16, 1, 1)
            with torch.no_grad():
                pred = model.predict(human, past, torch.full((16,), mood_index(mood)), generator=gen)
            cells.append(f"{pred.commands[:, :, yr].mean().item():+5.2f}")
        print(f"  {mood:8s}" + " " * 38 + "  ".join(cells))
    if args.windows is None:
        return
    w = load_windows(args.windows, m, model.config.future_frames)
    last = w.human[:, -1]
    bearing = np.degrees(np.arctan2(last[:, 1], last[:, 0]))
    mine = (w.mood == mood_index(args.mood)) & (last[:, 7] == 1)
    print(f"{args.mood} windows of {args.windows}: last-frame walk.yaw_rate, operator label / model")
    for lo, hi in BANDS:
        idx = np.flatnonzero(mine & (bearing >= lo) & (bearing < hi))[:200]
        if not len(idx):
            continue
        with torch.no_grad():
            pred = model.predict(torch.from_numpy(w.human[idx]), torch.from_numpy(w.past[idx]),
                                 torch.from_numpy(w.mood[idx]), generator=gen)
        print(f"  bearing [{lo:+d}, {hi:+d}) n={len(idx)}: {w.future[idx, -1, yr].mean():+.2f} / "
              f"{pred.commands[:, -1, yr].mean().item():+.2f}")


if __name__ == "__main__":
    main()
