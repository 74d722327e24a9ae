"""A faster inference path of :class:`CommandNetwork`: the whole diffusion sampler (eval mode, no dropout)
as one TorchScript function.

It computes exactly what ``nn.TransformerEncoder`` (post-norm, GELU) computes on the token sequence, for
either history layout (``history_tokens`` ``single`` or ``frame``: the condition tokens are opaque here),
followed by the DDPM posterior step of :class:`~autoop.model.diffusion.Diffusion`, but skips the work whose
result is known or unused:

* first layer: the Q/K/V projections of the condition tokens and of the 8 step tokens do not change over
  the denoising steps; they are projected once per prediction (the step tokens: once per weights). With
  guidance, the output and step tokens are the same in the conditional and the unconditional half, so
  they are encoded and projected once.
* last layer: only the output tokens are read (and the two query tokens at the last step, ``t = 0``, whose
  classifier heads the prediction returns), so only their rows get the query projection, the attention
  output, the feed-forward and the layer norms (keys/values still use all rows).
* ``heads_context = "condition"`` (the condition block attends to itself only) is the network's attention
  mask, added to the attention scores.
* guidance is combined on the last layer's output rows, before the (affine) command head, so the head
  runs on the B conditional rows only: ``head(lerp(h_u, h_c, w)) = lerp(head(h_u), head(h_c), w)``.
* everything that depends on the weights only (pre-scaled weights, MKL pre-packed weights, step tokens,
  the output-token map folded into the first layer) is built once and cached on the network
  (:func:`fused_weights`), keyed by every parameter's and buffer's identity, storage and in-place version
  counter, so optimizer steps, ``load_state_dict`` and in-place edits invalidate it.

Why TorchScript: at batch 1 a prediction is ~350 small tensor ops, and Python's per-op overhead was
about 1.5 ms of the 5 ms a guided prediction took in eager mode (``benchmarks/model_latency.py``). The
scripted loop runs the same ops without the Python interpreter between them. ``torch.jit.script`` is
deprecated in torch 2.13 but works; where it fails (another torch build, no MKL) the very same function
runs eagerly (:func:`sampler`), with the same results. The encoder GEMMs use MKL's pre-packed weights
(``torch.ops.mkl._mkl_linear``, what TorchInductor's CPU freezing uses) where the torch build has them,
else ``addmm`` (same results to float rounding). ``tests/test_model_network.py`` checks this path against
the plain ``nn.TransformerEncoder`` sampler. Design note: docs/model.md "Inference path".
"""

# ruff: noqa: UP006, UP035  (typing.List/Tuple: the signatures TorchScript compiles)
from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import List, Tuple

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


#: Whether this torch build has MKL's pre-packed linear (a property of the installed build, not state).
PACKED: bool = _packed_linear_available()

# ----------------------------------------------------------------------------------------------------------
# The scripted sampler. TorchScript compiles these functions: no globals, no dataclasses, typed lists.
# An affine map is a list [packed W, W (out, in), b, W^T]; a layer is the list of its six affine maps
# (q/k/v, q only, k/v only, attention output, feed-forward 1 and 2), then [ln1 w, ln1 b, ln2 w, ln2 b].
# ----------------------------------------------------------------------------------------------------------


def _affine(x: Tensor, a: List[Tensor], packed: bool) -> Tensor:
    """``x W^T + b`` on 2-D rows ``x (rows, in)``."""
    if packed:
        return torch.ops.mkl._mkl_linear(x, a[0], a[1], a[2], x.shape[0])
    return torch.addmm(a[2], x, a[3])


def _heads(x: Tensor, rows: int, heads: int, parts: int) -> Tensor:
    """``(rows * L, parts * d)`` -> ``(parts, rows * heads, L, hd)`` (one copy)."""
    n = x.shape[0]
    hd = x.shape[1] // parts // heads
    return x.view(rows, n // rows, parts, heads, hd).permute(2, 0, 3, 1, 4).reshape(parts, rows * heads, -1, hd)


def _attend_and_feed(layer: List[List[Tensor]], eps: List[float], rows: int, heads: int, x: Tensor, q: Tensor,
                     k: Tensor, v: Tensor, mask: Tensor, packed: bool) -> Tensor:
    """Rest of a post-norm layer on 2-D rows: ``x (rows * Lq, d)`` residual input of the rows computed,
    ``q (rows * heads, Lq, hd)`` pre-scaled, ``k, v (rows * heads, L, hd)``, ``mask`` the additive attention
    mask of those rows ``(Lq, L)`` (0 or -inf) or an empty tensor (none); returns ``(rows * Lq, d)``."""
    # softmax(q k^T) v written out with bmm: at <= 100 tokens it beats scaled_dot_product_attention on CPU
    scores = torch.bmm(q, k.transpose(1, 2))
    if mask.numel() > 0:
        scores = scores + mask
    a = torch.bmm(scores.softmax(-1), v)
    lq = q.shape[1]
    hd = q.shape[2]
    d = x.shape[1]
    a = a.view(rows, heads, lq, hd).transpose(1, 2).reshape(rows * lq, heads * hd)
    norms = layer[6]
    h = F.layer_norm(_affine(a, layer[3], packed).add_(x), [d], norms[0], norms[1], eps[0])
    f = _affine(F.gelu(_affine(h, layer[4], packed)), layer[5], packed)
    return F.layer_norm(f.add_(h), [d], norms[2], norms[3], eps[1])


def _sample(noise: List[Tensor], cond: Tensor, batch: int, guided: bool, weight: float, future: int, heads: int,
            step_tokens: Tensor, out_w_t: Tensor, out_b: Tensor, head_w: Tensor, head_b: Tensor,
            layers: List[List[List[Tensor]]], eps: List[List[float]], coef_x0: List[float],
            coef_xt: List[float], sigma: List[float], mask: Tensor, packed: bool) -> Tuple[Tensor, Tensor]:
    """The ancestral sampler with the fused denoiser.

    Args:
        noise: ``T`` tensors ``(B, N, 10)`` in the order :meth:`Diffusion.sample` draws them (``x_{T-1}``,
            then one per step ``t = T-1 .. 1``).
        cond: ``(R, Lc, d)`` condition tokens (R = B, or 2B with guidance: conditional rows first).
        step_tokens: ``(T, 4d)`` each step token and its first-layer q/k/v.
        out_w_t, out_b: ``(10, 4d)`` and ``(N, 4d)``: ``x_t`` -> output tokens and their first-layer q/k/v.
        head_w, head_b: the command head, ``(d, 10)`` and ``(10,)``.
        coef_x0, coef_xt, sigma: the posterior step's coefficients per step (``sigma[0] = 0``).
        mask: the additive attention mask ``(L, L)`` of the whole sequence (0 or -inf), or an empty tensor.

    Returns:
        the sample ``(B, N, 10)`` (normalized units) and the conditional query tokens ``(B, 2, d)`` of the
        last step.
    """
    rows = cond.shape[0]
    lc = cond.shape[1]
    d = cond.shape[2]
    n = future
    length = 1 + lc + n
    # the sequence (step, condition, output tokens) and its first-layer q/k/v, side by side
    seq = torch.empty([rows, length, 4 * d], dtype=cond.dtype, device=cond.device)
    seq[:, 1:1 + lc, :d] = cond
    seq[:, 1:1 + lc, d:] = _affine(cond.reshape(rows * lc, d), layers[0][0], packed).view(rows, lc, 3 * d)
    flat = seq.view(rows * length, 4 * d)
    steps = len(coef_x0)
    last = len(layers) - 1
    x_t = noise[0]
    queries = torch.empty([0])
    for j in range(steps):
        t = steps - 1 - j
        if batch == 1:
            out = torch.addmm(out_b, x_t[0], out_w_t)
        else:
            out = torch.matmul(x_t, out_w_t) + out_b
        seq[:batch, length - n:] = out
        if guided:
            seq[batch:, length - n:] = out
        seq[:, 0] = step_tokens[t]
        x = flat[:, :d]
        qkv = flat[:, d:]
        keep = n + 2 if t == 0 else n  # rows read from the last layer: (the 2 query tokens and) the outputs
        for i in range(last + 1):
            layer = layers[i]
            if i < last:
                if i > 0:
                    qkv = _affine(x, layer[0], packed)
                p = _heads(qkv, rows, heads, 3)
                x = _attend_and_feed(layer, eps[i], rows, heads, x, p[0], p[1], p[2], mask, packed)
            else:
                kept = x.reshape(rows, length, d)[:, length - keep:].reshape(rows * keep, d)
                if i > 0:
                    kv = _heads(_affine(x, layer[2], packed), rows, heads, 2)
                    k, v = kv[0], kv[1]
                    q = _heads(_affine(kept, layer[1], packed), rows, heads, 1)[0]
                else:
                    p = _heads(qkv, rows, heads, 3)
                    q, k, v = p[0][:, length - keep:], p[1], p[2]
                kept_mask = mask[length - keep:] if mask.numel() > 0 else mask
                x = _attend_and_feed(layer, eps[i], rows, heads, kept, q, k, v, kept_mask, packed)
        h = x.view(rows, keep, d)
        hc = torch.lerp(h[batch:], h[:batch], weight) if guided else h
        x0 = torch.addmm(head_b, hc[:, keep - n:].reshape(batch * n, d), head_w).view(batch, n, -1)
        x_next = (x0 * coef_x0[t]).add_(x_t, alpha=coef_xt[t])
        if t == 0:
            queries = h[:batch, :2]
        else:
            x_next = x_next.add_(noise[j + 1], alpha=sigma[t])
        x_t = x_next
    return x_t, queries


@functools.cache
def sampler() -> Callable[..., Tuple[Tensor, Tensor]]:
    """The scripted :func:`_sample`, compiled on first use (about half a second); the plain function where
    this torch build cannot script it (same results, slower)."""
    try:
        with warnings.catch_warnings():
            # deprecated in torch 2.13 in favour of torch.compile, which needs a C++ compiler at run time and
            # tens of seconds per shape; TorchScript still works in the torch this project pins
            warnings.simplefilter("ignore", DeprecationWarning)
            return torch.jit.script(_sample)
    except Exception:  # noqa: BLE001 - any failure to compile leaves the eager function, which is correct
        return _sample


# ----------------------------------------------------------------------------------------------------------
# Weight-derived tensors, cached per network.
# ----------------------------------------------------------------------------------------------------------


def _affine_map(w: Tensor, b: Tensor) -> List[Tensor]:
    """``[packed W, W, b, W^T]`` of the map ``x W^T + b`` (packed: an empty tensor without MKL)."""
    w = w.contiguous()
    packed = torch.ops.mkl._mkl_reorder_linear_weight(w, 64) if PACKED else torch.empty(0)
    return [packed, w, b, w.t().contiguous()]


def _unpack(layer: nn.TransformerEncoderLayer, heads: int) -> tuple[List[List[Tensor]], List[float]]:
    if layer.norm_first or layer.activation is not F.gelu:
        raise ValueError("the fused path supports post-norm GELU encoder layers only")
    a = layer.self_attn
    d = a.embed_dim
    scale = torch.ones(3 * d, dtype=a.in_proj_weight.dtype, device=a.in_proj_weight.device)
    scale[:d] = (d // heads) ** -0.5  # the query part pre-scaled by 1/sqrt(head dim)
    w_in, b_in = a.in_proj_weight * scale[:, None], a.in_proj_bias * scale
    maps = [_affine_map(w_in, b_in), _affine_map(w_in[:d], b_in[:d]), _affine_map(w_in[d:], b_in[d:]),
            _affine_map(a.out_proj.weight, a.out_proj.bias), _affine_map(layer.linear1.weight, layer.linear1.bias),
            _affine_map(layer.linear2.weight, layer.linear2.bias),
            [layer.norm1.weight, layer.norm1.bias, layer.norm2.weight, layer.norm2.bias]]
    return maps, [float(layer.norm1.eps), float(layer.norm2.eps)]


class FusedWeights:
    """Everything of the fused path that depends on the weights only: the unpacked layers, the step tokens
    with their first-layer q/k/v, the output-token map and the command head.

    Built by :func:`fused_weights`, which keeps one per network and rebuilds it when a weight changes.
    """

    def __init__(self, net: nn.Module) -> None:
        cfg = net.config
        unpacked = [_unpack(layer, cfg.num_heads) for layer in net.encoder.layers]
        self.layers = [u[0] for u in unpacked]
        self.eps = [u[1] for u in unpacked]
        first = self.layers[0][0]
        steps = net.step_tokens()  # (T, d)
        self.step_tokens = torch.cat([steps, _affine(steps, first, PACKED)], dim=1)  # (T, 4d)
        # output tokens and their first-layer q/k/v in one affine map of x_t:
        # tok = x_t W^T + (b + pe);  qkv = tok W_in^T + b_in
        enc = net.output_encoder
        bias = enc.bias + net.pe_future  # (N, d)
        out_w = torch.cat([enc.weight, first[1] @ enc.weight])  # (4d, 10)
        self.out_w_t = out_w.t().contiguous()  # (10, 4d)
        self.out_b = torch.cat([bias, _affine(bias, first, PACKED)], dim=1)  # (N, 4d)
        self.head_w = net.command_head.weight.t().contiguous()  # (d, 10)
        self.head_b = net.command_head.bias
        blocked = net.attention_mask  # (L, L) bool or empty: the network's heads_context mask
        self.mask = torch.zeros(blocked.shape, dtype=steps.dtype, device=steps.device).masked_fill_(
            blocked, float("-inf"))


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
        with torch.no_grad():
            cached = (key, FusedWeights(net))
        net.__dict__["_fused_weights"] = cached
    return cached[1]


def fused_sample(net: nn.Module, cond: Tensor, batch: int, guided: bool, weight: float,
                 noise: list[Tensor], coefficients: tuple[list[float], list[float], list[float]]
                 ) -> tuple[Tensor, Tensor]:
    """Sample with the fused denoiser (the network in eval mode).

    Args:
        net: the :class:`~autoop.model.network.CommandNetwork`.
        cond: ``(R, Lc, d)`` from ``net.condition_tokens`` (R = B, or 2B with guidance: the conditional rows
            first, then the unconditional ones).
        batch: B.
        guided: whether ``cond`` holds the two halves; ``weight`` is then the guidance weight ``w``.
        noise: the sampler's ``T`` noise draws (:meth:`Diffusion.draw_noise`).
        coefficients: :meth:`Diffusion.sampler_coefficients`.

    Returns:
        the sample ``(B, N, 10)`` in normalized units and the conditional query tokens ``(B, 2, d)``.
    """
    w = fused_weights(net)
    cfg = net.config
    coef_x0, coef_xt, sigma = coefficients
    return sampler()(noise, cond, batch, guided, float(weight), cfg.future_frames, cfg.num_heads, w.step_tokens,
                     w.out_w_t, w.out_b, w.head_w, w.head_b, w.layers, w.eps, coef_x0, coef_xt, sigma, w.mask,
                     PACKED)
