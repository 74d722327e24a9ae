"""Where a checkpoint's predicted commands depart from the operator's labels, per mood and channel (issue 16).

Open loop on label windows (an `autoop data dagger` round's ``.npz``: states a model visited, each labelled
by the scripted operator): one prediction per window (the model's guidance and sampler temperature unless given;
a deterministic baseline ignores it), before the runtime's filter. Per mood and channel, the mean of
prediction - label over the window's N frames and the windows (the bias: a reaction made too shallow or
too deep), and the RMSE. With ``--split-bearing``, each mood is also split by where the person is at the
window's last past frame: in front of the robot (bearing within 90 deg) or behind it, the situations that
ask a sad or shy operator to turn away or to keep the back turned.

With ``--by-step``, for each diffusion checkpoint also the denoiser's own x0 prediction at every step t
from ``x_t`` noised from the label (the training's task, one noise draw per window): the bias of the first
``--channels`` entry per step and group, so the steps whose prediction rests on the condition alone (the
noisiest) can be told from those that mostly copy ``x_t``.

Several checkpoints run on the same windows, so their rows compare directly:

    python benchmarks/open_loop_bias.py --windows ROUND.npz --checkpoint A --checkpoint B \\
        [--channels walk.vx walk.yaw_rate] [--windows-used 3000] [--temperature 1] [--guidance 1] [--split-bearing]
        [--by-step]
"""

from __future__ import annotations

import argparse

import numpy as np
import torch


def predict(model, w, idx: np.ndarray, seed: int, temperature: float | None, guidance: float | None = None,
            batch: int = 512) -> np.ndarray:
    """``(len(idx), N, 10)`` predicted commands of ``model`` on windows ``idx`` (raw units)."""
    out = []
    gen = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for s in range(0, len(idx), batch):
            j = idx[s:s + batch]
            p = model.predict(torch.from_numpy(w.human[j]), torch.from_numpy(w.past[j]), torch.from_numpy(w.mood[j]),
                              generator=gen, temperature=temperature, guidance=guidance)
            out.append(p.commands.numpy().astype(np.float64))
    return np.concatenate(out)


def denoiser_by_step(model, w, idx: np.ndarray, seed: int, batch: int = 512) -> np.ndarray:
    """``(T, len(idx), N, 10)``: the network's x0 prediction at each step t from the label noised to ``x_t``
    (raw units; the conditional pass, as training runs it)."""
    from autoop.model.model import continuous_target

    nz, net, diff, cfg = model.normalizer, model.network, model.diffusion, model.config
    gen = torch.Generator().manual_seed(seed)
    out = np.zeros((diff.steps, len(idx), cfg.future_frames, w.future.shape[2]))
    with torch.no_grad():
        for s in range(0, len(idx), batch):
            j = idx[s:s + batch]
            human, past = torch.from_numpy(w.human[j]), torch.from_numpy(w.past[j])
            h, p = nz.normalize_human(human), nz.normalize_past(past)
            x0 = nz.normalize_future(continuous_target(torch.from_numpy(w.future[j]), past, cfg))
            noise = torch.randn(tuple(x0.shape), generator=gen)
            mood = torch.from_numpy(w.mood[j])
            for t in range(diff.steps):
                tt = torch.full((len(j),), t, dtype=torch.int64)
                pred = nz.denormalize_future(net(diff.q_sample(x0, tt, noise), tt, h, p, mood).x0)
                if cfg.residual:
                    pred = pred + past[:, -1:, :pred.shape[2]]
                out[t, s:s + len(j)] = pred.numpy()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", action="append", required=True, help="a run directory (repeat to compare)")
    ap.add_argument("--windows", required=True, help="label windows (.npz of autoop data dagger)")
    ap.add_argument("--channels", nargs="+", default=["walk.vx", "walk.vy", "walk.yaw_rate"],
                    help="interface channels to show (default: the walking ones)")
    ap.add_argument("--windows-used", type=int, default=3000, help="windows drawn at random (all if fewer)")
    ap.add_argument("--seed", type=int, default=0, help="seeds the draw and the samplers' noise")
    ap.add_argument("--temperature", type=float, default=None,
                    help="the samplers' temperature (default: each checkpoint's own)")
    ap.add_argument("--guidance", type=float, default=None,
                    help="the samplers' guidance weight on the past commands (default: each checkpoint's own)")
    ap.add_argument("--split-bearing", action="store_true", help="split each mood by the person in front / behind")
    ap.add_argument("--by-step", action="store_true",
                    help="also the denoiser's x0 bias at every diffusion step (the first --channels entry)")
    args = ap.parse_args()

    from autoop.hri.dagger import load_windows
    from autoop.model import load_checkpoint
    from interface import CHANNEL_NAMES, MOODS

    unknown = [c for c in args.channels if c not in CHANNEL_NAMES]
    if unknown:
        ap.error(f"--channels: unknown {', '.join(unknown)}; known: {', '.join(CHANNEL_NAMES)}")
    chans = [CHANNEL_NAMES.index(c) for c in args.channels]
    torch.set_num_threads(1)
    models = [load_checkpoint(c)[0].eval() for c in args.checkpoint]
    m0 = models[0].config
    if any((m.config.past_frames, m.config.future_frames) != (m0.past_frames, m0.future_frames) for m in models):
        ap.error("the checkpoints must share M and N (the windows are cut for one)")
    w = load_windows(args.windows, m0.past_frames, m0.future_frames)
    n = len(w.future)
    idx = np.sort(np.random.default_rng(args.seed).choice(n, min(n, args.windows_used), replace=False))
    labels = w.future[idx].astype(np.float64)
    preds = [predict(m, w, idx, args.seed, args.temperature, args.guidance) for m in models]
    mood = w.mood[idx]
    last = w.human[idx, -1]  # the person at the last past frame, robot heading frame (x forward)
    front = np.abs(np.arctan2(last[:, 1], last[:, 0])) < np.pi / 2
    groups: list[tuple[str, np.ndarray]] = []
    for k, name in enumerate(MOODS):
        sel = mood == k
        if not sel.any():
            continue
        groups.append((name, sel))
        if args.split_bearing:
            groups += [(f"{name}, person in front", sel & front), (f"{name}, person behind", sel & ~front)]
    print(f"{len(idx)} windows of {args.windows}; prediction - label, mean over frames and windows (RMSE)\n")
    print("| checkpoint | group | windows | " + " | ".join(f"{c} label mean | {c} bias (RMSE)"
                                                          for c in args.channels) + " |")
    print("|---|---|---|" + "---|---|" * len(chans))
    for ck, p in zip(args.checkpoint, preds):
        for name, sel in groups:
            if not sel.any():
                continue
            cells = []
            for c in chans:
                lab, d = labels[sel][..., c], p[sel][..., c] - labels[sel][..., c]
                cells.append(f"{lab.mean():+.3f} | {d.mean():+.3f} ({np.sqrt((d ** 2).mean()):.3f})")
            print(f"| {ck} | {name} | {int(sel.sum())} | " + " | ".join(cells) + " |")
    if args.by_step:
        c = chans[0]
        for ck, m in zip(args.checkpoint, models):
            if m.diffusion is None:
                continue
            steps = denoiser_by_step(m, w, idx, args.seed)
            abar = [float(v) for v in m.diffusion.alphas_cumprod]
            print(f"\n{ck}: the denoiser's {args.channels[0]} bias (RMSE) at each step t from x_t noised from "
                  f"the label\n")
            print("| group | " + " | ".join(f"t={t} (abar {a:.2f})" for t, a in enumerate(abar)) + " |")
            print("|---|" + "---|" * len(abar))
            for name, sel in groups:
                if sel.any():
                    d = steps[:, sel][..., c] - labels[sel][None, ..., c]
                    print(f"| {name} | " + " | ".join(f"{x.mean():+.3f} ({np.sqrt((x ** 2).mean()):.3f})" for x in d)
                          + " |")


if __name__ == "__main__":
    main()
