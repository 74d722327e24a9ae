"""A faster inference path of :class:`CommandNetwork` for the diffusion sampler (eval mode, no dropout).

It computes exactly what ``nn.TransformerEncoder`` (post-norm, GELU) computes on the token sequence, but
skips the work whose result is known or unused:

* first layer: the Q/K/V projections of the condition tokens and of the 8 step tokens do not change over
  the denoising steps; they are projected once per prediction. With guidance, the output and step tokens
  are the same in the conditional and the unconditional half, so they are encoded and projected once.
* last layer: only the query tokens and the output tokens are read, so only their rows get the query
  projection, the attention output, the feed-forward and the layer norms (keys/values still use all rows).

At batch 1 this roughly halves the multiply-adds per step (see ``benchmarks/model_latency.py``).
``tests/test_model_network.py`` checks it against the plain forward pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn


@dataclass(frozen=True)
class _Layer:
    """One encoder layer's weights; the query rows of the input projection pre-scaled by 1/sqrt(hd)."""

    w_in: Tensor  # (3d, d): scaled Wq, Wk, Wv
    b_in: Tensor
    w_q: Tensor  # views of the scaled query rows / the key-value rows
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
    scale = torch.ones(3 * d, 1, dtype=a.in_proj_weight.dtype, device=a.in_proj_weight.device)
    scale[:d] = (d // heads) ** -0.5
    w_in, b_in = a.in_proj_weight * scale, a.in_proj_bias * scale[:, 0]
    return _Layer(w_in, b_in, w_in[:d], b_in[:d], w_in[d:], b_in[d:], a.out_proj.weight, a.out_proj.bias,
                  layer.linear1.weight, layer.linear1.bias, layer.linear2.weight, layer.linear2.bias,
                  (layer.norm1.weight, layer.norm1.bias, layer.norm1.eps),
                  (layer.norm2.weight, layer.norm2.bias, layer.norm2.eps))


def _attend_and_feed(p: _Layer, heads: int, x: Tensor, q: Tensor, k: Tensor, v: Tensor) -> Tensor:
    """Rest of a post-norm layer: ``x (R, Lq, d)`` residual rows, ``q (R, Lq, d)`` (pre-scaled),
    ``k, v (R, L, d)``."""
    r, lq, d = q.shape
    hd = d // heads
    # softmax(q k^T) v written out: at these lengths (<= 100 tokens) it beats the fused CPU kernel of
    # scaled_dot_product_attention
    scores = torch.matmul(q.view(r, lq, heads, hd).transpose(1, 2), k.view(r, -1, heads, hd).permute(0, 2, 3, 1))
    a = torch.matmul(scores.softmax(-1), v.view(r, -1, heads, hd).transpose(1, 2))
    a = a.transpose(1, 2).reshape(r, lq, d)
    h = F.layer_norm(x + F.linear(a, p.w_out, p.b_out), (d,), p.ln1[0], p.ln1[1], p.ln1[2])
    f = F.linear(F.gelu(F.linear(h, p.w1, p.b1)), p.w2, p.b2)
    return F.layer_norm(h + f, (d,), p.ln2[0], p.ln2[1], p.ln2[2])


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
        self.cond_qkv = F.linear(cond, first.w_in, first.b_in)  # (R, Lc, 3d)
        self.step_qkv = F.linear(self.step_tokens, first.w_in, first.b_in)  # (T, 3d)
        # output tokens and their first-layer q/k/v in one affine map of x_t:
        # tok = x_t W^T + (b + pe);  qkv = tok W_in^T + b_in
        enc = net.output_encoder
        bias = enc.bias + net.pe_future  # (N, d)
        self.out_w = torch.cat([enc.weight, first.w_in @ enc.weight])  # (4d, 10)
        self.out_b = torch.cat([bias, F.linear(bias, first.w_in, first.b_in)], dim=1)  # (N, 4d)
        # rows read from the last layer: the two query tokens and the N output tokens (contiguous)
        self.keep = self.n + 2

    def _repeat(self, t: Tensor) -> Tensor:
        if not self.guided:
            return t
        return t.expand(2, -1, -1) if t.shape[0] == 1 else torch.cat([t, t])

    def __call__(self, x_t: Tensor, t: int) -> tuple[Tensor, Tensor]:
        """``x_t (B, N, 10)`` -> ``x0_hat (R, N, 10)`` and the query tokens ``(R, 2, d)``."""
        d, rows, keep = self.d, self.rows, self.keep
        both = F.linear(x_t, self.out_w) + self.out_b  # (B, N, 4d), shared by both halves
        out, out_qkv = self._repeat(both[..., :d]), self._repeat(both[..., d:])
        x = torch.cat([self.step_tokens[t].expand(rows, 1, d), self.cond, out], dim=1)
        qkv = torch.cat([self.step_qkv[t].expand(rows, 1, 3 * d), self.cond_qkv, out_qkv], dim=1)
        last = len(self.layers) - 1
        for i, p in enumerate(self.layers):
            if i < last:
                if i > 0:
                    qkv = F.linear(x, p.w_in, p.b_in)
                q, k, v = qkv.split(d, dim=-1)
                x = _attend_and_feed(p, self.heads, x, q, k, v)
            else:
                if i > 0:
                    k, v = F.linear(x, p.w_kv, p.b_kv).split(d, dim=-1)
                    q = F.linear(x[:, -keep:], p.w_q, p.b_q)
                else:
                    q, k, v = qkv.split(d, dim=-1)
                    q = q[:, -keep:]
                x = _attend_and_feed(p, self.heads, x[:, -keep:], q, k, v)
        return self.head(x[:, 2:]), x[:, :2]
