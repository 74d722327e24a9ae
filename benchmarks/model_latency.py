"""Latency of one full prediction of the command model on one CPU thread.

One prediction = normalization, the 8 denoising steps (with guidance: conditional and unconditional
passes in one batch of 2), the classifier heads and denormalization: what the runtime calls per window.
Measures p50/p99 over ``--calls`` calls at batch 1 after a warm-up, for the default-size ``ours``
(fused inference path and the plain ``nn.TransformerEncoder`` path), ``ours`` without guidance, and the
``transformer`` baseline, each with both history layouts (``history_tokens`` ``single``: one token per
history group, 31 tokens; ``frame``: one per past frame, 59 tokens). The cases take turns in blocks of
``--block`` consecutive calls: within a block one model runs over and over, as in the runtime (its weights
stay in cache; call-by-call interleaving of eight models measured each call cold, ~0.8 ms slower), and the
turns spread load from other processes over all cases. Then throughput at batch 64. Untrained weights: latency
does not depend on the weight values. ``min`` is the fastest call: on a machine shared with other jobs it
is the closest to the unloaded latency. The load average is printed before and after.

    python benchmarks/model_latency.py [--calls 300] [--block 30] [--threads 1] [--history single,frame]
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np
import torch

from autoop.model import CommandModel, Normalizer, model_config

#: The guided case measured (the issue's target counts guidance in): the weight of the first default config.
GUIDED: float = 1.5


def _model(variant: str, history: str = "single", seed: int = 0) -> CommandModel:
    rng = np.random.default_rng(seed)
    cfg = replace(model_config("default", variant), history_tokens=history)
    m, n = cfg.past_frames, cfg.future_frames
    norm = Normalizer.fit(rng.normal(size=(64, m, 8)), rng.normal(size=(64, m, 11)), rng.normal(size=(64, n, 10)))
    with torch.random.fork_rng():
        torch.manual_seed(seed)
        return CommandModel(cfg, norm, torch.ones(16), torch.ones(2)).eval()


def _inputs(model: CommandModel, batch: int, seed: int = 0) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    m = model.config.past_frames
    return (torch.randn(batch, m, 8, generator=g), torch.randn(batch, m, 11, generator=g),
            torch.randint(0, 5, (batch,), generator=g))


def _time_calls(cases: dict[str, tuple], calls: int, warmup: int, block: int) -> dict[str, np.ndarray]:
    """Per-call seconds of each ``name -> (model, fused, guidance, inputs)``: the cases take turns in blocks
    of ``block`` consecutive calls (a runtime calls one model over and over, so its weights stay in cache;
    the turns spread load from other processes over all cases), each block after ``warmup`` calls."""
    g = torch.Generator().manual_seed(0)
    out: dict[str, list[float]] = {k: [] for k in cases}
    while any(len(v) < calls for v in out.values()):
        for name, (model, fused, guidance, inputs) in cases.items():
            model.fused_inference = fused
            for i in range(warmup + min(block, calls - len(out[name]))):
                t0 = time.perf_counter()
                model.predict(*inputs, generator=g, guidance=guidance)
                dt = time.perf_counter() - t0
                if i >= warmup:
                    out[name].append(dt)
    return {k: np.asarray(v) for k, v in out.items()}


def _load() -> str:
    return " ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=300)
    ap.add_argument("--warmup", type=int, default=5, help="calls before each block that are not timed")
    ap.add_argument("--block", type=int, default=30, help="consecutive timed calls of one case per turn")
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--throughput-batch", type=int, default=64)
    ap.add_argument("--history", default="single,frame", help="comma-separated history_tokens layouts")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    layouts = [h.strip() for h in args.history.split(",") if h.strip()]

    cases: dict[str, tuple] = {}
    models: dict[str, tuple[CommandModel, CommandModel]] = {}
    for hist in layouts:
        ours, base = _model("ours", hist), _model("transformer", hist)
        models[hist] = (ours, base)
        x1, xb1 = _inputs(ours, 1), _inputs(base, 1)
        # guided: the conditional and unconditional passes in one batch of 2 (the issue's "guidance
        # included"); w = 1: one pass (the shipped default, docs/model.md)
        cases[f"{hist}: ours, guidance {GUIDED:g} (fused)"] = (ours, True, GUIDED, x1)
        cases[f"{hist}: ours, guidance {GUIDED:g} (plain encoder)"] = (ours, False, GUIDED, x1)
        cases[f"{hist}: ours, guidance 1 (fused)"] = (ours, True, 1.0, x1)
        cases[f"{hist}: transformer baseline"] = (base, True, None, xb1)
    before = _load()
    times = _time_calls(cases, args.calls, args.warmup, args.block)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} thread(s), {os.cpu_count()} CPUs, "
          f"load average {before} before, {_load()} after; batch 1, {args.calls} calls per case, the cases "
          f"taking turns in blocks of {args.block} (each after {args.warmup} untimed calls)")
    print(f"{'case':48s} {'p50 ms':>8s} {'p99 ms':>8s} {'min ms':>8s}")
    for name, t in times.items():
        print(f"{name:48s} {np.percentile(t, 50) * 1e3:8.2f} {np.percentile(t, 99) * 1e3:8.2f} "
              f"{t.min() * 1e3:8.2f}")

    b = args.throughput_batch
    reps = 10
    print(f"\nthroughput at batch {b} (mean of {reps} calls, layouts interleaved; load average {_load()})")
    tp: dict[str, list[float]] = {}
    runs = []
    for hist, (ours, base) in models.items():
        for name, model, w in ((f"{hist}: ours, guidance {GUIDED:g} (fused)", ours, GUIDED),
                               (f"{hist}: ours, guidance 1 (fused)", ours, 1.0),
                               (f"{hist}: transformer baseline", base, None)):
            model.fused_inference = True
            runs.append((name, model, _inputs(model, b), w))
            tp[name] = []
    g = torch.Generator().manual_seed(0)
    for rep in range(reps + 1):
        for name, model, inputs, w in runs:
            t0 = time.perf_counter()
            model.predict(*inputs, generator=g, guidance=w)
            if rep:  # the first round warms up
                tp[name].append(time.perf_counter() - t0)
    for name, ts in tp.items():
        dt = float(np.mean(ts))
        print(f"{name:48s} {dt * 1e3:8.2f} ms/batch {b / dt:10.0f} windows/s")


if __name__ == "__main__":
    main()
