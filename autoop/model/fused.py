"""A faster inference path of :class:`CommandNetwork` for the diffusion sampler (eval mode, no dropout).

It computes exactly what ``nn.TransformerEncoder`` (post-norm, GELU) computes on the token sequence, for
either history layout (``history_tokens`` ``single`` or ``frame``: the condition tokens are opaque here),
but skips the work whose result is known or unused:

* first layer: the Q/K/V projections of the condition tokens and of the 8 step tokens do not change over
  the denoising steps; they are projected once per prediction (the step tokens: once per weights). With
  guidance, the output and step tokens are the same in the conditional and the unconditional half, so
  they are encoded and projected once.
* last layer: only the query tokens and the output tokens are read, so only their rows get the query
  projection, the attention output, the feed-forward and the layer norms (keys/values still use all rows).
* everything that depends on the weights only (transposed and pre-scaled weights, step tokens, the output
  token map folded into the first layer) is built once and cached on the network (:func:`fused_weights`),
  keyed by every parameter's and buffer's identity, storage and in-place version counter, so optimizer
  steps, ``load_state_dict`` and in-place edits invalidate it.

It works on 2-D rows with pre-transposed weights, which cuts the number of small tensor ops (the per-op
overhead dominates at batch 1). The encoder layers' GEMMs use MKL's pre-packed weights
(``torch.ops.mkl._mkl_linear``, what TorchInductor's CPU freezing uses) where the torch build has them, so
the weights are not re-packed on every call; elsewhere they fall back to ``addmm`` (same results to float
rounding). See ``benchmarks/model_latency.py``; ``tests/test_model_network.py``
checks it against the plain ``nn.TransformerEncoder`` forward pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def _packed_linear_available() -> bool:
    try:
        w = torch.zeros(2, 2)
        torch.ops.mkl._mkl_linear(torch.zeros(1, 2), torch.ops.mkl._mkl_reorder_linear_weight(w, 1), w, None, 1)
    except (AttributeError, RuntimeError):
        return False
    return True


_PACKED = _packed_linear_available()


class _Affine:
    """``x W^T + b`` on 2-D rows: MKL's pre-packed GEMM where torch has it, else ``addmm``."""

    __slots__ = ("w", "w_t", "b", "packed")

    def __init__(self, w_t: Tensor, b: Tensor) -> None:
        self.w_t, self.b = w_t, b
        self.w = w_t.t().contiguous()
        self.packed = torch.ops.mkl._mkl_reorder_linear_weight(self.w, 64) if _PACKED else None

    def __call__(self, x: Tensor) -> Tensor:
        if self.packed is None:
            return torch.addmm(self.b, x, self.w_t)
        return torch.ops.mkl._mkl_linear(x, self.packed, self.w, self.b, x.shape[0])


@dataclass(frozen=True)
class _Layer:
    """One encoder layer's affine maps (the query part of ``f_in`` and ``f_q`` pre-scaled by 1/sqrt(hd))
    and its two layer norms (weight, bias, eps)."""

    f_in: _Affine  # x -> scaled q, k, v (3d)
    f_q: _Affine  # the q part of f_in
    f_kv: _Affine  # the k, v part of f_in
    f_out: _Affine
    f1: _Affine
    f2: _Affine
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
    return _Layer(_Affine(w_in, b_in), _Affine(w_in[:, :d], b_in[:d]), _Affine(w_in[:, d:], b_in[d:]),
                  _Affine(a.out_proj.weight.t(), a.out_proj.bias),
                  _Affine(layer.linear1.weight.t(), layer.linear1.bias),
                  _Affine(layer.linear2.weight.t(), layer.linear2.bias),
                  (layer.norm1.weight, layer.norm1.bias, layer.norm1.eps),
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
    h = F.layer_norm(p.f_out(a).add_(x), (d,), p.ln1[0], p.ln1[1], p.ln1[2])
    f = p.f2(F.gelu(p.f1(h)))
    return F.layer_norm(f.add_(h), (d,), p.ln2[0], p.ln2[1], p.ln2[2])


class FusedWeights:
    """Everything of the fused path that depends on the weights only: the unpacked layers, the step tokens
    and their first-layer q/k/v, the output-token map and the command head (transposed for ``addmm``).

    Built by :func:`fused_weights`, which keeps one per network and rebuilds it when a weight changes.
    """

    def __init__(self, net: nn.Module) -> None:
        cfg = net.config
        self.layers = [_unpack(layer, cfg.num_heads) for layer in net.encoder.layers]
        first = self.layers[0].f_in
        self.w_in_t = first.w  # (3d, d), for F.linear on the 3-D condition tokens
        self.b_in = first.b
        self.step_tokens = net.step_tokens()  # (T, d)
        self.step_qkv = first(self.step_tokens)  # (T, 3d)
        # output tokens and their first-layer q/k/v in one affine map of x_t:
        # tok = x_t W^T + (b + pe);  qkv = tok W_in^T + b_in
        enc = net.output_encoder
        bias = enc.bias + net.pe_future  # (N, d)
        self.out_w = torch.cat([enc.weight, (enc.weight.t() @ first.w_t).t()])  # (4d, 10)
        self.out_w_t = self.out_w.t().contiguous()  # (10, 4d)
        self.out_b = torch.cat([bias, first(bias)], dim=1)  # (N, 4d)
        self.head_w = net.command_head.weight.t()  # (d, 10)
        self.head_b = net.command_head.bias


def _tensors(module: nn.Module, out: list[Tensor]) -> list[Tensor]:
    """Every parameter and buffer of ``module`` and its children (a plain walk: ``module.parameters()``
    costs several times more, and this runs once per prediction)."""
    out.extend(t for t in module._parameters.values() if t is not None)
    out.extend(t for t in module._buffers.values() if t is not None)
    for child in module._modules.values():
        if child is not None:
            _tensors(child, out)
    return out


def _weights_key(net: nn.Module) -> tuple:
    """Identity, storage and in-place version of every tensor the fused weights derive from."""
    return tuple((id(t), t.data_ptr(), t._version) for t in _tensors(net, []))


def fused_weights(net: nn.Module) -> FusedWeights:
    """The network's :class:`FusedWeights`, cached on it; rebuilt when any parameter or buffer was replaced
    or modified in place (optimizer steps, ``load_state_dict``, ``.to()``, in-place edits bump a tensor's
    version counter or change its storage)."""
    key = _weights_key(net)
    cached = net.__dict__.get("_fused_weights")
    if cached is None or cached[0] != key:
        cached = (key, FusedWeights(net))
        net.__dict__["_fused_weights"] = cached
    return cached[1]


class FusedDenoiser:
    """One prediction's denoiser: ``x0_hat, queries = denoiser(x_t, t)``.

    Args:
        net: the network (eval mode). Weight-derived tensors come from :func:`fused_weights` (rebuilt only
            when a weight changed).
        cond: ``(R, Lc, d)`` condition tokens from ``net.condition_tokens`` (R = B, or 2B with guidance:
            conditional rows first, then the unconditional ones). Any ``Lc`` works (both history layouts).
        guided: whether ``cond`` holds the two halves.
    """

    def __init__(self, net: nn.Module, cond: Tensor, guided: bool) -> None:
        cfg = net.config
        d = cfg.latent_dim
        self.heads, self.n, self.guided, self.d = cfg.num_heads, cfg.future_frames, guided, d
        w = fused_weights(net)
        self.w = w
        self.layers = w.layers
        self.rows = cond.shape[0]
        self.cond = cond
        self.cond_qkv = F.linear(cond, w.w_in_t, w.b_in)  # (R, Lc, 3d)
        # rows read from the last layer: the two query tokens and the N output tokens (contiguous)
        self.keep = self.n + 2

    def _repeat(self, t: Tensor) -> Tensor:
        if not self.guided:
            return t
        return t.expand(2, -1, -1) if t.shape[0] == 1 else torch.cat([t, t])

    def __call__(self, x_t: Tensor, t: int) -> tuple[Tensor, Tensor]:
        """``x_t (B, N, 10)`` -> ``x0_hat (R, N, 10)`` and the query tokens ``(R, 2, d)``."""
        d, rows, keep, heads, w = self.d, self.rows, self.keep, self.heads, self.w
        if x_t.shape[0] == 1:  # (1, N, 4d), shared by both halves
            both = torch.addmm(w.out_b, x_t[0], w.out_w_t)[None]
        else:
            both = F.linear(x_t, w.out_w) + w.out_b
        out, out_qkv = self._repeat(both[..., :d]), self._repeat(both[..., d:])
        x = torch.cat([w.step_tokens[t].expand(rows, 1, d), self.cond, out], dim=1)
        qkv = torch.cat([w.step_qkv[t].expand(rows, 1, 3 * d), self.cond_qkv, out_qkv], dim=1)
        x = x.view(-1, d)  # (R * L, d)
        qkv = qkv.view(-1, 3 * d)
        last = len(self.layers) - 1
        for i, p in enumerate(self.layers):
            if i < last:
                if i > 0:
                    qkv = p.f_in(x)
                q, k, v = _heads(qkv, rows, heads, 3)
                x = _attend_and_feed(p, rows, heads, x, q, k, v)
                continue
            kept = x.view(rows, -1, d)[:, -keep:].reshape(rows * keep, d)
            if i > 0:
                k, v = _heads(p.f_kv(x), rows, heads, 2)
                q = _heads(p.f_q(kept), rows, heads, 1)[0]
            else:
                q, k, v = _heads(qkv, rows, heads, 3)
                q = q[:, -keep:]
            x = _attend_and_feed(p, rows, heads, kept, q, k, v)
        # the head on all kept rows as one addmm (2 query rows more than needed: cheaper than a gather)
        y = torch.addmm(w.head_b, x, w.head_w).view(rows, keep, -1)
        return y[:, 2:], x.view(rows, keep, d)[:, :2]
