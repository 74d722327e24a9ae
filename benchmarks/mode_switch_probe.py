"""Diagnostic: does a checkpoint's mode head see when the operator switches, or repeat the past mode flag?

On the label windows of a DAgger round (``autoop data dagger``: the operator's labels on the states a model
visits), per mood and per cell (last past frame's mode -> the label's mode), the mean p(walk) the mode head
gives (conditional pass, the runtime's guidance 1, heads read at the last denoising step). A head that only
repeats the past flag gives the same p(walk) in the "stand -> walk" cell as in "stand -> stand"; a head that
imitates gives a higher one (docs/model.md, "The mode switch weight").

    python benchmarks/mode_switch_probe.py --checkpoint RUN --windows round.npz
    python benchmarks/mode_switch_probe.py --checkpoint RUN --data HELD_OUT_DATASET [--stride 5]

With ``--data`` the windows are the operator's own recorded windows of a dataset (every episode, every
``--stride`` frames: pass a held-out collection, e.g. ``mm_test``), and it also prints the argmax read-out's
accuracy: over all windows, over the windows whose label's mode differs from the last past frame's
(switches), and over those where the operator starts walking (docs/model.md, "Heads that read the history
alone").
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    src = ap.add_mutually_exclusive_group(required=True)
    src.add_argument("--windows", help="a DAgger round's window file")
    src.add_argument("--data", help="a dataset (held out from training): its own recorded windows")
    ap.add_argument("--stride", type=int, default=5, help="with --data: frames between windows (default 5)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from autoop.hri.dagger import load_windows
    from autoop.model import load_checkpoint
    from interface import MODES, MOODS

    torch.set_num_threads(1)
    model = load_checkpoint(args.checkpoint)[0].eval()
    m, n = model.config.past_frames, model.config.future_frames
    if args.windows:
        w = load_windows(args.windows, m, n)
    else:
        from autoop.data.store import Dataset
        from autoop.train.windows import dataset_windows

        ds = Dataset.open(args.data)
        w = dataset_windows(ds, range(len(ds)), m, n, stride=args.stride)
    source = args.windows or args.data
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
    print(f"{args.checkpoint} on {source}: mean p(walk) (windows) per cell past -> label")
    print(f"{'mood':8s} " + " ".join(f"{a + ' -> ' + b:>22s}" for a, b in cells))
    for i, mood in enumerate(MOODS):
        row = []
        for a, b in cells:
            sel = (w.mood == i) & (past_walk == (a == "walk")) & (label_walk == (b == "walk"))
            row.append(f"{p[sel].mean():.3f} ({sel.sum():5d})" if sel.any() else "-")
        print(f"{mood:8s} " + " ".join(f"{c:>22s}" for c in row))
    pred_walk = p >= 0.5  # the argmax read-out of two classes
    switch = past_walk != label_walk
    starts = switch & label_walk
    print(f"argmax: accuracy {np.mean(pred_walk == label_walk):.3f} ({len(p)} windows), on switches "
          f"{np.mean(pred_walk[switch] == label_walk[switch]):.3f} ({switch.sum()}), where the operator starts "
          f"walking {np.mean(pred_walk[starts]):.3f} ({starts.sum()}); label walk {label_walk.mean():.3f}, "
          f"predicted walk {pred_walk.mean():.3f}")


if __name__ == "__main__":
    main()
