"""Diagnostic: does a checkpoint's mode head see when the operator switches, or repeat the past mode flag?

On the label windows of a DAgger round (``autoop data dagger``: the operator's labels on the states a model
visits), per mood and per cell (last past frame's mode -> the label's mode), the mean p(walk) the mode head
gives (conditional pass, the runtime's guidance 1, heads read at the last denoising step). A head that only
repeats the past flag gives the same p(walk) in the "stand -> walk" cell as in "stand -> stand"; a head that
imitates gives a higher one (docs/model.md, "The mode switch weight").

    python benchmarks/mode_switch_probe.py --checkpoint RUN --windows round.npz
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--windows", required=True, help="a DAgger round's window file")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from autoop.hri.dagger import load_windows
    from autoop.model import load_checkpoint
    from interface import MODES, MOODS

    torch.set_num_threads(1)
    model = load_checkpoint(args.checkpoint)[0].eval()
    w = load_windows(args.windows, model.config.past_frames, model.config.future_frames)
    gen = torch.Generator().manual_seed(args.seed)
    walk = MODES.index("walk")
    p_walk = []
    for i in range(0, len(w.human), 512):
        sl = slice(i, i + 512)
        with torch.no_grad():
            pred = model.predict(torch.from_numpy(w.human[sl]), torch.from_numpy(w.past[sl]),
                                 torch.from_numpy(w.mood[sl]), generator=gen)
        p_walk.append(torch.softmax(pred.mode_logits, -1)[:, walk].numpy())
    p = np.concatenate(p_walk)
    past_walk = w.past[:, -1, 10] > 0.5
    label_walk = w.mode == walk
    cells = [("stand", "stand"), ("stand", "walk"), ("walk", "walk"), ("walk", "stand")]
    print(f"{args.checkpoint} on {args.windows}: mean p(walk) (windows) per cell past -> label")
    print(f"{'mood':8s} " + " ".join(f"{a + ' -> ' + b:>22s}" for a, b in cells))
    for i, mood in enumerate(MOODS):
        row = []
        for a, b in cells:
            sel = (w.mood == i) & (past_walk == (a == "walk")) & (label_walk == (b == "walk"))
            row.append(f"{p[sel].mean():.3f} ({sel.sum():5d})" if sel.any() else "-")
        print(f"{mood:8s} " + " ".join(f"{c:>22s}" for c in row))


if __name__ == "__main__":
    main()
