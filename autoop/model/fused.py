"""A faster inference path of :class:`CommandNetwork` for the diffusion sampler (eval mode, no dropout).

It computes exactly what ``nn.TransformerEncoder`` (post-norm, GELU) computes on the token sequence, but
skips the work whose result is known or unused:

* first layer: the Q/K/V projections of the condition tokens and of the 8 step tokens do not change over
  the denoising steps; they are projected once per prediction. With guidance, the output and step tokens
  are the same in the conditional and the unconditional half, so they are encoded and projected once.
* last layer: only the query tokens and the output tokens are read, so only their rows get the query
  projection, the attention output, the feed-forward and the layer norms (keys/values still use all rows).

For the default sizes at batch 1 with guidance this is about 23 M instead of 35 M multiply-adds per step;
it also works on 2-D rows with pre-transposed weights, which cuts the number of small tensor ops (the
per-op overhead dominates at batch 1). See ``benchmarks/model_latency.py``;
``tests/test_model_network.py`` checks it against the plain ``nn.TransformerEncoder`` forward pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn


@dataclass(frozen=True)
class _Layer:
    """One encoder layer's weights, transposed for ``addmm``; the query part pre-scaled by 1/sqrt(hd)."""

    w_in: Tensor  # (d, 3d): scaled Wq, Wk, Wv, transposed
    b_in: Tensor
    w_q: Tensor  # (d, d) / (d, 2d) views of w_in
    b_q: Tensor
    w_kv: Tensor
    b_kv: Tensor
    w_out: Tensor
    b_out: Tensor
    w1: Tensor
    b1: Tensor
    w2: Tensor
    b2: Tensor
    ln1: tuple[Tensor, Tensor, float]
    ln2: tuple[Tensor, Tensor, float]


def _unpack(layer: nn.TransformerEncoderLayer, heads: int) -> _Layer:
    if layer.norm_first or layer.activation is not F.gelu:
        raise ValueError("the fused path supports post-norm GELU encoder layers only")
    a = layer.self_attn
    d = a.embed_dim
    scale = torch.ones(3 * d, dtype=a.in_proj_weight.dtype, device=a.in_proj_weight.device)
    scale[:d] = (d // heads) ** -0.5
    w_in, b_in = (a.in_proj_weight * scale[:, None]).t(), a.in_proj_bias * scale
    return _Layer(w_in, b_in, w_in[:, :d], b_in[:d], w_in[:, d:], b_in[d:], a.out_proj.weight.t(),
                  a.out_proj.bias, layer.linear1.weight.t(), layer.linear1.bias, layer.linear2.weight.t(),
                  layer.linear2.bias, (layer.norm1.weight, layer.norm1.bias, layer.norm1.eps),
                  (layer.norm2.weight, layer.norm2.bias, layer.norm2.eps))


def _heads(x: Tensor, rows: int, heads: int, parts: int) -> Tensor:
    """``(rows * L, parts * d)`` -> ``(parts, rows * heads, L, hd)`` (one copy)."""
    n, width = x.shape
    hd = width // parts // heads
    return x.view(rows, n // rows, parts, heads, hd).permute(2, 0, 3, 1, 4).reshape(parts, rows * heads, -1, hd)


def _attend_and_feed(p: _Layer, rows: int, heads: int, x: Tensor, q: Tensor, k: Tensor, v: Tensor) -> Tensor:
    """Rest of a post-norm layer on 2-D rows.

    Args:
        x: ``(rows * Lq, d)`` residual input of the rows computed.
        q: ``(rows * heads, Lq, hd)``, pre-scaled; ``k, v``: ``(rows * heads, L, hd)``.

    Returns:
        ``(rows * Lq, d)``.
    """
    # softmax(q k^T) v written out with bmm: at <= 100 tokens it beats scaled_dot_product_attention on CPU
    a = torch.bmm(torch.bmm(q, k.transpose(1, 2)).softmax(-1), v)
    lq, hd = q.shape[1], q.shape[2]
    a = a.view(rows, heads, lq, hd).transpose(1, 2).reshape(rows * lq, heads * hd)
    d = x.shape[1]
    h = F.layer_norm(torch.addmm(p.b_out, a, p.w_out).add_(x), (d,), p.ln1[0], p.ln1[1], p.ln1[2])
    f = torch.addmm(p.b2, F.gelu(torch.addmm(p.b1, h, p.w1)), p.w2)
    return F.layer_norm(f.add_(h), (d,), p.ln2[0], p.ln2[1], p.ln2[2])


class FusedDenoiser:
    """One prediction's denoiser: ``x0_hat, queries = denoiser(x_t, t)``.

    Args:
        net: the network (eval mode). Weights are read when the denoiser is built (once per prediction).
        cond: ``(R, Lc, d)`` condition tokens from ``net.condition_tokens`` (R = B, or 2B with guidance:
            conditional rows first, then the unconditional ones).
        guided: whether ``cond`` holds the two halves.
    """

    def __init__(self, net: nn.Module, cond: Tensor, guided: bool) -> None:
        cfg = net.config
        d = cfg.latent_dim
        self.heads, self.n, self.guided, self.d = cfg.num_heads, cfg.future_frames, guided, d
        self.layers = [_unpack(layer, cfg.num_heads) for layer in net.encoder.layers]
        self.head = net.command_head
        first = self.layers[0]
        self.rows = cond.shape[0]
        self.cond = cond
        self.step_tokens = net.step_tokens()  # (T, d)
        self.cond_qkv = F.linear(cond, first.w_in.t(), first.b_in)  # (R, Lc, 3d)
        self.step_qkv = torch.addmm(first.b_in, self.step_tokens, first.w_in)  # (T, 3d)
        # output tokens and their first-layer q/k/v in one affine map of x_t:
        # tok = x_t W^T + (b + pe);  qkv = tok W_in^T + b_in
        enc = net.output_encoder
        bias = enc.bias + net.pe_future  # (N, d)
        self.out_w = torch.cat([enc.weight, (enc.weight.t() @ first.w_in).t()])  # (4d, 10)
        self.out_b = torch.cat([bias, torch.addmm(first.b_in, bias, first.w_in)], dim=1)  # (N, 4d)
        # rows read from the last layer: the two query tokens and the N output tokens (contiguous)
        self.keep = self.n + 2

    def _repeat(self, t: Tensor) -> Tensor:
        if not self.guided:
            return t
        return t.expand(2, -1, -1) if t.shape[0] == 1 else torch.cat([t, t])

    def __call__(self, x_t: Tensor, t: int) -> tuple[Tensor, Tensor]:
        """``x_t (B, N, 10)`` -> ``x0_hat (R, N, 10)`` and the query tokens ``(R, 2, d)``."""
        d, rows, keep, heads = self.d, self.rows, self.keep, self.heads
        both = F.linear(x_t, self.out_w) + self.out_b  # (B, N, 4d), shared by both halves
        out, out_qkv = self._repeat(both[..., :d]), self._repeat(both[..., d:])
        x = torch.cat([self.step_tokens[t].expand(rows, 1, d), self.cond, out], dim=1)
        qkv = torch.cat([self.step_qkv[t].expand(rows, 1, 3 * d), self.cond_qkv, out_qkv], dim=1)
        x = x.view(-1, d)  # (R * L, d)
        qkv = qkv.view(-1, 3 * d)
        last = len(self.layers) - 1
        for i, p in enumerate(self.layers):
            if i < last:
                if i > 0:
                    qkv = torch.addmm(p.b_in, x, p.w_in)
                q, k, v = _heads(qkv, rows, heads, 3)
                x = _attend_and_feed(p, rows, heads, x, q, k, v)
                continue
            kept = x.view(rows, -1, d)[:, -keep:].reshape(rows * keep, d)
            if i > 0:
                k, v = _heads(torch.addmm(p.b_kv, x, p.w_kv), rows, heads, 2)
                q = _heads(torch.addmm(p.b_q, kept, p.w_q), rows, heads, 1)[0]
            else:
                q, k, v = _heads(qkv, rows, heads, 3)
                q = q[:, -keep:]
            x = _attend_and_feed(p, rows, heads, kept, q, k, v).view(rows, keep, d)
        return self.head(x[:, 2:]), x[:, :2]
