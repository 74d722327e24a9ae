"""Diagnostic: is a checkpoint a good imitation *open loop*, mood by mood?

On tracked windows of a dataset (e.g. the fidelity set's ``training`` part, whose episodes no training
run saw), the model predicts each window from the operator's real past commands and from neutral ones.
Per mood and channel it prints the correlation of the predicted window-mean command with the operator's,
the spread of both, and the predicted against the recorded walk share. Good open-loop numbers with a poor
closed loop (``autoop fidelity``) point at covariate shift (docs/model.md, "Fidelity levers").

    python benchmarks/open_loop_by_mood.py --checkpoint RUN --data fidelity-v1/training [--windows 300]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

CHANNELS = ("walk.vx", "walk.yaw_rate", "head.yaw")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--windows", type=int, default=300, help="tracked windows per mood (stride 20)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from autoop.data.store import Dataset
    from autoop.model import load_checkpoint
    from autoop.train.windows import make_windows
    from interface import MODES, MOODS, channel_index

    torch.set_num_threads(1)
    model = load_checkpoint(args.checkpoint)[0].eval()
    ds = Dataset.open(args.data)
    w = make_windows([ds.episode(i) for i in range(len(ds))], model.config.past_frames, model.config.future_frames,
                     stride=20)
    gen = torch.Generator().manual_seed(args.seed)
    walk = MODES.index("walk")
    print(f"{'mood':8s} {'past':8s} " + " | ".join(f"{c:>13s} r  sd pred/true" for c in CHANNELS) + " | walk pred/true")
    for mi, mood in enumerate(MOODS):
        idx = np.flatnonzero((w.mood == mi) & (w.human[:, -1, 7] == 1))[:args.windows]
        if not len(idx):
            continue
        human, past = torch.from_numpy(w.human[idx]), torch.from_numpy(w.past[idx])
        neutral = torch.cat([torch.zeros_like(past[..., :10]), past[..., 10:]], -1)
        for label, p in (("real", past), ("neutral", neutral)):
            with torch.no_grad():
                pred = model.predict(human, p, torch.full((len(idx),), mi), generator=gen)
            cells = []
            for ch in CHANNELS:
                c = channel_index(ch)
                true, got = w.future[idx, :, c].mean(1), pred.commands[:, :, c].numpy().mean(1)
                cells.append(f"{np.corrcoef(true, got)[0, 1]:15.2f} {got.std():5.2f}/{true.std():.2f}")
            share = np.mean(pred.mode_logits.argmax(-1).numpy() == walk)
            print(f"{mood:8s} {label:8s} " + " | ".join(cells) + f" | {share:.2f}/{np.mean(w.mode[idx] == walk):.2f}")


if __name__ == "__main__":
    main()
