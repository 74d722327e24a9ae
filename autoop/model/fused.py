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
    w_in: Tensor
    b_in: Tensor
    w_out: Tensor
    b_out: Tensor
    w1: Tensor
    b1: Tensor
    w2: Tensor
    b2: Tensor
    ln1: tuple[Tensor, Tensor, float]
    ln2: tuple[Tensor, Tensor, float]


def _unpack(layer: nn.TransformerEncoderLayer) -> _Layer:
    if layer.norm_first or layer.activation is not F.gelu:
        raise ValueError("the fused path supports post-norm GELU encoder layers only")
    a = layer.self_attn
    return _Layer(a.in_proj_weight, a.in_proj_bias, a.out_proj.weight, a.out_proj.bias,
                  layer.linear1.weight, layer.linear1.bias, layer.linear2.weight, layer.linear2.bias,
                  (layer.norm1.weight, layer.norm1.bias, layer.norm1.eps),
                  (layer.norm2.weight, layer.norm2.bias, layer.norm2.eps))


def _attend_and_feed(p: _Layer, heads: int, x: Tensor, q: Tensor, k: Tensor, v: Tensor) -> Tensor:
    """Rest of a post-norm layer: ``x (R, Lq, d)`` residual rows, ``q (R, Lq, d)``, ``k, v (R, L, d)``."""
    r, lq, d = q.shape
    hd = d // heads
    # softmax(q k^T / sqrt(hd)) v written out: at these lengths (<= 100 tokens) it beats the fused
    # CPU kernel of scaled_dot_product_attention
    scores = torch.matmul((q * hd**-0.5).view(r, lq, heads, hd).transpose(1, 2),
                          k.view(r, -1, heads, hd).permute(0, 2, 3, 1))
    a = torch.matmul(scores.softmax(-1), v.view(r, -1, heads, hd).transpose(1, 2))
    a = a.transpose(1, 2).reshape(r, lq, d)
    h = F.layer_norm(x + F.linear(a, p.w_out, p.b_out), (d,), p.ln1[0], p.ln1[1], p.ln1[2])
    f = F.linear(F.gelu(F.linear(h, p.w1, p.b1)), p.w2, p.b2)
    return F.layer_norm(h + f, (d,), p.ln2[0], p.ln2[1], p.ln2[2])


class FusedDenoiser:
    """One prediction's denoiser: ``x0_hat, queries = denoiser(x_t, t)``.

    Args:
        net: the network (eval mode; its weights are used in place, not copied).
        cond: ``(R, Lc, d)`` condition tokens from ``net.condition_tokens`` (R = B, or 2B with guidance:
            conditional rows first, then the unconditional ones).
        guided: whether ``cond`` holds the two halves.
    """

    def __init__(self, net: nn.Module, cond: Tensor, guided: bool) -> None:
        cfg = net.config
        self.heads, self.n, self.guided, self.d = cfg.num_heads, cfg.future_frames, guided, cfg.latent_dim
        self.layers = [_unpack(layer) for layer in net.encoder.layers]
        self.net = net
        first = self.layers[0]
        self.rows = cond.shape[0]
        self.cond = cond
        self.step_tokens = net.step_tokens()  # (T, d)
        self.cond_qkv = F.linear(cond, first.w_in, first.b_in)  # (R, Lc, 3d)
        self.step_qkv = F.linear(self.step_tokens, first.w_in, first.b_in)  # (T, 3d)
        # rows read from the last layer: the two query tokens and the N output tokens (contiguous)
        self.keep = self.n + 2

    def __call__(self, x_t: Tensor, t: int) -> tuple[Tensor, Tensor]:
        """``x_t (B, N, 10)`` -> ``x0_hat (R, N, 10)`` and the query tokens ``(R, 2, d)``."""
        net, d, rows, keep = self.net, self.d, self.rows, self.keep
        first = self.layers[0]
        out = net.output_encoder(x_t) + net.pe_future  # (B, N, d), shared by both halves
        out_qkv = F.linear(out, first.w_in, first.b_in)
        if self.guided:
            out, out_qkv = torch.cat([out, out]), torch.cat([out_qkv, out_qkv])
        x = torch.cat([self.step_tokens[t].expand(rows, 1, d), self.cond, out], dim=1)
        qkv = torch.cat([self.step_qkv[t].expand(rows, 1, 3 * d), self.cond_qkv, out_qkv], dim=1)
        last = len(self.layers) - 1
        for i, p in enumerate(self.layers):
            if i > 0:
                qkv = F.linear(x, p.w_in, p.b_in) if i < last else None
            if i < last:
                q, k, v = qkv.split(d, dim=-1)
                x = _attend_and_feed(p, self.heads, x, q, k, v)
            else:
                if qkv is None:
                    k, v = F.linear(x, p.w_in[d:], p.b_in[d:]).split(d, dim=-1)
                    q = F.linear(x[:, -keep:], p.w_in[:d], p.b_in[:d])
                else:
                    q, k, v = qkv.split(d, dim=-1)
                    q = q[:, -keep:]
                x = _attend_and_feed(p, self.heads, x[:, -keep:], q, k, v)
        return net.command_head(x[:, 2:]), x[:, :2]
