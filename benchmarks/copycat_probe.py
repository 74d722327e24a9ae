"""Diagnostic: does a checkpoint use the person, or only repeat its own past commands (the copycat problem)?

On test-split windows (tracked person) of a dataset, the model predicts one window twice: with the real
past commands, and with *neutral* past commands (every channel 0, the mode flag kept): the state a closed
loop starts from, and where a copycat model stays. For each channel it prints the correlation of the
predicted last frame of the window with the operator's (``corr true``) and the spread of the predictions
(``std pred``, against the operator's ``std true``). A model that uses the person keeps a high ``corr
true`` with neutral past commands; a copycat's predictions collapse to ~0 spread there.

    python benchmarks/copycat_probe.py --checkpoint RUN --data DATASET [--guidance 1.0,1.5] [--windows 600]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

CHANNELS = {"walk.vx": 0, "walk.yaw_rate": 2, "head.yaw": 4, "head.pitch": 3}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--data", required=True)
    ap.add_argument("--guidance", default=None, help="comma-separated weights (default: the model's)")
    ap.add_argument("--windows", type=int, default=600)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()

    from autoop.data.store import Dataset
    from autoop.model.checkpoint import load_checkpoint
    from autoop.train.windows import make_windows

    torch.set_num_threads(1)
    model, _ = load_checkpoint(args.checkpoint)
    model.eval()
    ds = Dataset.open(args.data)
    test = [ds.episode(e.index) for e in ds.episodes if e.meta.extra.get("split") == "test"]
    if not test:
        raise SystemExit(f"{args.data}: no test-split episodes")
    w = make_windows(test, model.config.past_frames, model.config.future_frames, stride=10)
    sel = np.nonzero(w.human[:, -1, 7] > 0.5)[0]
    sel = sel[np.linspace(0, len(sel) - 1, min(args.windows, len(sel))).astype(int)]
    human, past, mood = (torch.from_numpy(w.human[sel]), torch.from_numpy(w.past[sel]),
                         torch.from_numpy(w.mood[sel]))
    neutral = past.clone()
    neutral[..., :10] = 0.0
    true_end = w.future[sel, -1]
    weights = [None] if args.guidance is None else [float(x) for x in args.guidance.split(",")]
    print(f"{args.checkpoint}: {len(sel)} test windows from {len(test)} episodes")
    print(f"{'past commands':14s} {'guidance':>8s} " + " ".join(f"{c + ' corr/std':>22s}" for c in CHANNELS))
    print(f"{'(operator)':14s} {'':>8s} " + " ".join(f"{'1.00':>11s}/{true_end[:, i].std():<10.3f}"
                                                      for i in CHANNELS.values()))
    for g in weights:
        for name, p in (("real", past), ("neutral", neutral)):
            gen = torch.Generator().manual_seed(args.seed)
            pred = model.predict(human, p, mood, generator=gen, guidance=g).commands[:, -1].numpy()
            cells = []
            for i in CHANNELS.values():
                c = np.corrcoef(pred[:, i], true_end[:, i])[0, 1] if pred[:, i].std() > 0 else float("nan")
                cells.append(f"{c:>11.2f}/{pred[:, i].std():<10.3f}")
            label = "model" if g is None else f"{g:g}"
            print(f"{name:14s} {label:>8s} " + " ".join(cells))


if __name__ == "__main__":
    main()
