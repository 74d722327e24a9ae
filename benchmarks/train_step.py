"""Time of one training step of the default-size command model, per history layout.

One step = what ``autoop.train.trainer`` does per step: the loss of a batch (diffusion step, noise and
condition mask drawn, forward), backward, gradient clipping at norm 1, an AdamW step and the EMA update.
Synthetic windows (the step time does not depend on the values). The layouts (``history_tokens``
``single`` and ``frame``) are interleaved step by step so that load from other processes hits both alike;
the load average is printed before and after.

    python benchmarks/train_step.py [--steps 30] [--batch 128] [--threads 2] [--variant ours]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np
import torch

from autoop.model import CommandModel, Normalizer, model_config
from autoop.train.trainer import _Ema


def _setup(variant: str, history: str, batch: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    cfg = replace(model_config("default", variant), history_tokens=history)
    m, n = cfg.past_frames, cfg.future_frames
    human = rng.normal(size=(batch, m, 8)).astype(np.float32)
    human[..., 7] = 1.0
    past = rng.uniform(-1, 1, size=(batch, m, 11)).astype(np.float32)
    future = rng.uniform(-1, 1, size=(batch, n, 10)).astype(np.float32)
    norm = Normalizer.fit(human, past, future)
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        model = CommandModel(cfg, norm, torch.ones(16), torch.ones(2)).train()
    data = {"human": torch.from_numpy(human), "past": torch.from_numpy(past), "future": torch.from_numpy(future),
            "behavior": torch.zeros(batch, dtype=torch.int64), "mode": torch.zeros(batch, dtype=torch.int64),
            "mood": torch.zeros(batch, dtype=torch.int64)}
    params = [p for p in model.parameters() if p.requires_grad]
    opt = torch.optim.AdamW(params, lr=1e-4, weight_decay=0.0)
    ema = _Ema(model, 0.999)
    n_params = sum(p.numel() for p in params)

    def step(s: int) -> None:
        losses = model.loss(data, generator=torch.Generator().manual_seed(s))
        opt.zero_grad(set_to_none=True)
        losses["total"].backward()
        torch.nn.utils.clip_grad_norm_(params, 1.0)
        opt.step()
        ema.update(model, s)

    return step, n_params, cfg.sequence_length


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=30)
    ap.add_argument("--warmup", type=int, default=3)
    ap.add_argument("--batch", type=int, default=128)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--variant", default="ours")
    ap.add_argument("--history", default="single,frame", help="comma-separated history_tokens layouts")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    cases = {h: _setup(args.variant, h, args.batch) for h in (x.strip() for x in args.history.split(",")) if h}
    times: dict[str, list[float]] = {h: [] for h in cases}
    before = _load()
    for s in range(args.warmup + args.steps):
        for h, (step, _, _) in cases.items():
            t0 = time.perf_counter()
            step(s)
            if s >= args.warmup:
                times[h].append(time.perf_counter() - t0)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), {os.cpu_count()} CPUs, load average "
          f"{before} before, {_load()} after; {args.variant}, batch {args.batch}, {args.steps} steps after "
          f"{args.warmup} warm-up, layouts interleaved")
    print(f"{'history_tokens':16s} {'tokens':>6s} {'params':>9s} {'p50 s':>7s} {'mean s':>7s} {'min s':>7s} "
          f"{'steps/min':>9s}")
    for h, t in times.items():
        a = np.asarray(t)
        _, n_params, length = cases[h]
        print(f"{h:16s} {length:6d} {n_params:9d} {np.median(a):7.3f} {a.mean():7.3f} {a.min():7.3f} "
              f"{60 / np.median(a):9.0f}")


if __name__ == "__main__":
    main()
