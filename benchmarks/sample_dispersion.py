"""How much a checkpoint's samples vary within a window against the operator's labels, per channel (issue 16).

Open loop on label windows (a `autoop data dagger` round's ``.npz``: the states a model visited, labelled by
the scripted operator): one sample per window (its own noise, the model's guidance, before the runtime's
filter). Per channel, the SD over a window's N frames (the fast variation within a plan) and the SD of the
window means across windows (the level), each as sample / label. A ratio well below 1 within windows with
the level's near 1 is a sampler that gets each window's level right and leaves out the operator's fast
variation: what the operator-vs-model discriminator reads in the postural channels (docs/model.md, "Plan
boundaries").

    python benchmarks/sample_dispersion.py --checkpoint RUN --windows ROUND.npz [--windows-used 1500] [--seed 0]
        [--sampler-variance posterior|beta]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--windows", required=True, help="label windows (.npz of autoop data dagger)")
    ap.add_argument("--windows-used", type=int, default=1500, help="windows drawn at random (all if fewer)")
    ap.add_argument("--seed", type=int, default=0, help="seeds the draw and the sampler's noise")
    ap.add_argument("--sampler-variance", choices=["posterior", "beta"], default=None,
                    help="the sampler's step variance (default: the checkpoint's)")
    args = ap.parse_args()

    from autoop.hri.dagger import load_windows
    from autoop.model import load_checkpoint
    from interface import CHANNEL_NAMES

    torch.set_num_threads(1)
    model = load_checkpoint(args.checkpoint)[0].eval()
    w = load_windows(args.windows, model.config.past_frames, model.config.future_frames)  # checked, finite
    n = len(w.future)
    idx = np.sort(np.random.default_rng(args.seed).choice(n, min(n, args.windows_used), replace=False))
    labels = w.future[idx].astype(np.float64)
    with torch.no_grad():
        pred = model.predict(torch.from_numpy(w.human[idx]), torch.from_numpy(w.past[idx]),
                             torch.from_numpy(w.mood[idx]), generator=torch.Generator().manual_seed(args.seed),
                             variance=args.sampler_variance)
    samples = pred.commands.numpy().astype(np.float64)
    within_s, within_l = samples.std(axis=1).mean(axis=0), labels.std(axis=1).mean(axis=0)
    level_s, level_l = samples.mean(axis=1).std(axis=0), labels.mean(axis=1).std(axis=0)
    variance = args.sampler_variance or model.config.sampler_variance
    print(f"{args.checkpoint} ({variance} variance) on {len(idx)} windows of {args.windows}")
    print("| channel | SD within a window, sample / label | ratio | SD of window means, sample / label | ratio |")
    print("|---|---|---|---|---|")
    for c, a, b, x, y in zip(CHANNEL_NAMES, within_s, within_l, level_s, level_l, strict=True):
        print(f"| {c} | {a:.4f} / {b:.4f} | {a / b:.2f} | {x:.4f} / {y:.4f} | {x / y:.2f} |")


if __name__ == "__main__":
    main()
