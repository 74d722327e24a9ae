"""Mode averaging (issue 18, item 4): on windows where the operators' reactions differ, does a deterministic
model predict the mean of the reactions (between the modes) where the diffusion model's samples fall on them?

The windows are a dataset's (``--split``, default test: episodes no training saw) whose last past frame is in
a matched situation (:mod:`autoop.eval.modality`: ``ahead-far``, ``close-turn-away``) with the person
tracked and the label's mode walk. Each window gives one value per channel: the future window's mean
stick (the N predicted frames), for the operator's label and for each ``--checkpoint``; a diffusion model
gives ``--samples`` values per window (each its own noise), the deterministic baseline one. Per situation
and channel it prints the values' modality (minority sign, bimodality coefficient, mixture BIC gain), the
share between the labels' two modes (the interval between the means of a 2-component mixture fitted to
the labels, each narrowed by 2 SD), and the Wasserstein-1 distance to the labels. For a diffusion model
it also prints its samples averaged per window: what it predicts "on average", which is where a
deterministic model trained with MSE is pulled.

    python benchmarks/mode_averaging.py --data DS --checkpoint runs/transformer_s0 --checkpoint runs/ours_s0 \\
        [--split test] [--samples 8] [--figure mode_averaging.png] [--json mode_averaging.json]

Open loop on recorded states: the closed-loop consequences are the fidelity benchmark's (`autoop fidelity`).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import torch


def window_values(commands: np.ndarray, idx: np.ndarray, bearing: np.ndarray, channel: str) -> np.ndarray:
    """``(len(idx),)`` window-mean values of ``channel`` of ``commands (S, N, 10)`` at ``idx``."""
    from autoop.eval.modality import channel_value

    return channel_value(channel, commands[idx].mean(1), bearing[idx])


def predict(model, w, idx: np.ndarray, samples: int, seed: int, batch: int = 512) -> np.ndarray:
    """``(samples, len(idx), N, 10)`` predicted commands (1 sample for a deterministic model)."""
    k = samples if model.config.diffusion else 1
    out = np.empty((k, len(idx), model.config.future_frames, 10), np.float32)
    gen = torch.Generator().manual_seed(seed)
    for s in range(k):
        for a in range(0, len(idx), batch):
            j = idx[a:a + batch]
            with torch.no_grad():
                pred = model.predict(torch.from_numpy(w.human[j]), torch.from_numpy(w.past[j]),
                                     torch.from_numpy(w.mood[j]), generator=gen)
            out[s, a:a + len(j)] = pred.commands.numpy()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--data", required=True, help="dataset (e.g. a multimodal collection)")
    ap.add_argument("--checkpoint", action="append", required=True, help="run directory; repeat")
    ap.add_argument("--split", default="test", choices=("train", "test", "all"))
    ap.add_argument("--samples", type=int, default=8, help="samples per window of a diffusion model")
    ap.add_argument("--max-windows", type=int, default=400, help="windows per situation (evenly spaced)")
    ap.add_argument("--stride", type=int, default=5, help="frames between window starts")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--figure", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if args.samples < 1 or args.max_windows < 1 or args.stride < 1:
        raise SystemExit("mode_averaging: --samples, --max-windows and --stride must be positive")

    from scipy.stats import wasserstein_distance

    from autoop.data.store import Dataset
    from autoop.eval.evaluate import select_episodes
    from autoop.eval.modality import SITUATIONS, modality, mode_gap, share_between, situation_windows
    from autoop.model import load_checkpoint
    from autoop.train.windows import make_windows
    from interface import MODES, MOODS

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    ds = Dataset.open(args.data)
    episodes = [ds.episode(i) for i in select_episodes(ds, args.split, MOODS)]
    models = {Path(c).name: load_checkpoint(c)[0].eval() for c in args.checkpoint}
    shapes = {(m.config.past_frames, m.config.future_frames) for m in models.values()}
    if len(shapes) != 1:
        raise SystemExit(f"mode_averaging: the checkpoints need the same M and N, got {sorted(shapes)}")
    (m_past, n_future), = shapes
    w = make_windows(episodes, m_past, n_future, stride=args.stride)
    last = w.human[:, -1]
    bearing = np.arctan2(last[:, 1], last[:, 0])
    sits = situation_windows(last, w.mood, w.mode == MODES.index("walk"))
    for sit, idx in sits.items():  # evenly spaced, at most --max-windows
        if len(idx) > args.max_windows:
            sits[sit] = idx[np.linspace(0, len(idx) - 1, args.max_windows).round().astype(int)]
    preds = {name: {sit: predict(m, w, idx, args.samples, args.seed) for sit, idx in sits.items() if len(idx)}
             for name, m in models.items()}

    rows, hists = [], {}
    print(f"{args.data} ({args.split}: {len(episodes)} episodes, {len(w.mood)} windows at stride {args.stride}); "
          f"{time.perf_counter() - t0:.0f} s\n")
    print("| situation | channel | source | windows | values | minority sign | bimodality | BIC gain (components) "
          "| between the labels' modes | W1 to labels |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for sit, chans in SITUATIONS.items():
        idx = sits[sit]
        if not len(idx):
            print(f"| {sit} | - | (no window) | 0 | | | | | | |")
            continue
        for ch in chans:
            labels = window_values(w.future, idx, bearing, ch)
            gap = mode_gap(labels, args.seed)
            sources = {"operator labels": labels}
            for name, p in preds.items():
                vals = np.stack([window_values(p[sit][s], np.arange(len(idx)), bearing[idx], ch)
                                 for s in range(p[sit].shape[0])])
                kind = "samples" if models[name].config.diffusion else "prediction"
                sources[f"{name} ({kind})"] = vals.ravel()
                if vals.shape[0] > 1:
                    sources[f"{name} (mean of {vals.shape[0]} samples)"] = vals.mean(0)
            hists[(sit, ch)] = sources
            for src, v in sources.items():
                mo = modality(v, args.seed)
                row = {"situation": sit, "channel": ch, "source": src, "windows": len(idx), "values": mo.n,
                       "minority_sign": mo.minority_sign, "bimodality": mo.bimodality, "dbic": mo.dbic,
                       "components": mo.components, "between": share_between(v, gap),
                       "w1": float(wasserstein_distance(v, labels)), "gap": gap}
                rows.append(row)
                print(f"| {sit} | {ch} | {src} | {len(idx)} | {mo.n} | {mo.minority_sign:.2f} | {mo.bimodality:.2f} "
                      f"| {mo.dbic:.3f} ({mo.components}) | {row['between']:.2f} | {row['w1']:.3f} |")
    gaps = {f"{r['situation']} {r['channel']}": r["gap"] for r in rows if r["source"] == "operator labels"}
    print("\nthe labels' mode gaps: " + ", ".join(f"{k}: " + ("none" if g is None else f"({g[0]:+.2f}, {g[1]:+.2f})")
                                                for k, g in gaps.items()))
    if args.json:
        Path(args.json).write_text(json.dumps({"data": args.data, "split": args.split, "samples": args.samples,
                                               "checkpoints": args.checkpoint, "rows": rows}, indent=1))
    if args.figure:
        figure(hists, args.figure)


def figure(hists: dict, path: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axs = plt.subplots(1, len(hists), figsize=(4.6 * len(hists), 3.8), squeeze=False)
    bins = np.linspace(-1, 1, 41)
    for ax, ((sit, ch), sources) in zip(axs[0], hists.items()):
        for src, v in sources.items():
            style = {"histtype": "stepfilled", "alpha": 0.35} if src == "operator labels" else {"histtype": "step",
                                                                                             "lw": 1.6}
            ax.hist(np.clip(v, -1, 1), bins=bins, density=True, label=f"{src} ({len(v)})", **style)
        ax.set_title(f"{sit}: {ch}", fontsize=9)
        ax.set_xlabel("window-mean stick (normalized)")
        ax.legend(fontsize=7)
    axs[0][0].set_ylabel("density")
    fig.tight_layout()
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    main()
