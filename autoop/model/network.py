"""The transformer of the command model (docs/model.md "Network").

Token sequence, in this order (``d = latent_dim``):

1. diffusion-step token: sinusoidal embedding of ``t`` -> MLP (absent for the baseline);
2. mood token: embedding of the mood index;
3. human history: ``history_tokens = "single"`` (default): ONE token, the ``(M, 8)`` history flattened
   through its own MLP ``Linear(8M -> d), GELU, Linear(d -> d)``; ``"frame"``: one token per past frame,
   ``Linear(8 -> d)``;
4. past commands: likewise, ONE token from ``Linear(11M -> d), GELU, Linear(d -> d)`` or one token per
   frame from ``Linear(11 -> d)``;
5. behavior query token, mode query token (learned);
6. output tokens: ``Linear(10 -> d)`` of ``x_t`` per future frame (diffusion), or learned query tokens
   (baseline).

Fixed sinusoidal positional encodings are added to group 6 and, with ``"frame"``, to groups 3 and 4, by
frame index within the group. The single history tokens get no positional encoding: the frame order lives
inside their MLP, and the bias of the MLP's last ``Linear`` is a learned per-group offset (what a learned
type embedding would add). Condition masking happens *after* the encoders: a masked group's token(s) are
replaced by one learned null token per group (with ``"frame"`` broadcast over frames, then the positional
encoding is added as for real tokens), never by zeroing the raw input, because a zero raw input is a real
condition.

All inputs are in normalized units (see :mod:`autoop.model.normalization`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from torch import Tensor, nn

from autoop.model.config import ModelConfig
from interface.behaviors import NUM_BEHAVIOR_CLASSES, mood_behavior_mask
from interface.channels import NUM_CHANNELS
from interface.modes import MODES
from interface.moods import MOODS

#: Per-frame widths of the raw inputs.
HUMAN_FEATURES: int = 8
PAST_FEATURES: int = NUM_CHANNELS + 1
NUM_MODES: int = len(MODES)


def sinusoidal_encoding(length: int, dim: int) -> Tensor:
    """``(length, dim)`` float32 fixed encodings of positions ``0 .. length-1`` (Vaswani et al.)."""
    position = torch.arange(length, dtype=torch.float64)[:, None]
    div = torch.exp(torch.arange(0, dim, 2, dtype=torch.float64) * (-math.log(10000.0) / dim))
    pe = torch.zeros(length, dim, dtype=torch.float64)
    pe[:, 0::2] = torch.sin(position * div)
    pe[:, 1::2] = torch.cos(position * div)
    return pe.float()


def mood_mask_table() -> Tensor:
    """``(moods, NUM_BEHAVIOR_CLASSES)`` bool: True where a mood may emit the behavior class."""
    return torch.tensor([mood_behavior_mask(m) for m in MOODS], dtype=torch.bool)


def heads_context_mask(config: ModelConfig) -> Tensor:
    """The encoder's attention mask for ``config.heads_context``: ``(L, L)`` bool, True where a row's token
    may not attend to a column's, L = ``config.sequence_length``; an empty tensor for ``"all"`` (no mask).

    With ``"condition"`` the condition block (mood, history and the two query tokens) attends to itself
    only, never to the diffusion step token or the output tokens; every other row attends to everything.
    """
    if config.heads_context == "all":
        return torch.zeros(0, 0, dtype=torch.bool)
    length = config.sequence_length
    start = int(config.diffusion)
    end = start + 1 + 2 * config.history_length + 2
    mask = torch.zeros(length, length, dtype=torch.bool)
    mask[start:end] = True
    mask[start:end, start:end] = False
    return mask


def _history_mlp(inputs: int, d: int) -> nn.Sequential:
    """Encoder of one flattened history group into one token (``history_tokens = "single"``)."""
    return nn.Sequential(nn.Linear(inputs, d), nn.GELU(), nn.Linear(d, d))


@dataclass(frozen=True)
class NetworkOutput:
    """One forward pass.

    Attributes:
        x0: ``(B, N, 10)`` predicted clean commands (diffusion) or the baseline's output, normalized units.
        behavior_logits: ``(B, 16)``; classes the mood does not use are ``-inf``.
        mode_logits: ``(B, 2)`` in :data:`interface.MODES` order.
    """

    x0: Tensor
    behavior_logits: Tensor
    mode_logits: Tensor


class CommandNetwork(nn.Module):
    """Transformer encoder over condition, query and output tokens (see the module docstring)."""

    def __init__(self, config: ModelConfig) -> None:
        super().__init__()
        self.config = config
        d, m, n = config.latent_dim, config.past_frames, config.future_frames
        if config.history_tokens == "single":
            self.human_encoder = _history_mlp(m * HUMAN_FEATURES, d)
            self.past_encoder = _history_mlp(m * PAST_FEATURES, d)
        else:
            self.human_encoder = nn.Linear(HUMAN_FEATURES, d)
            self.past_encoder = nn.Linear(PAST_FEATURES, d)
        self.mood_embedding = nn.Embedding(len(MOODS), d)
        if config.operators:  # row 0: "any operator"; added to the mood token
            self.operator_embedding = nn.Embedding(len(config.operators) + 1, d)
        self.null_human = nn.Parameter(torch.randn(d) * 0.02)
        self.null_commands = nn.Parameter(torch.randn(d) * 0.02)
        self.behavior_query = nn.Parameter(torch.randn(d) * 0.02)
        self.mode_query = nn.Parameter(torch.randn(d) * 0.02)
        if config.diffusion:
            self.step_mlp = nn.Sequential(nn.Linear(d, d), nn.SiLU(), nn.Linear(d, d))
            self.output_encoder = nn.Linear(NUM_CHANNELS, d)
            self.register_buffer("step_pe", sinusoidal_encoding(config.diffusion_steps, d), persistent=False)
        else:
            self.output_queries = nn.Parameter(torch.randn(n, d) * 0.02)
        layer = nn.TransformerEncoderLayer(d, config.num_heads, config.ff_dim, config.dropout,
                                           activation="gelu", batch_first=True)
        self.encoder = nn.TransformerEncoder(layer, config.num_layers, enable_nested_tensor=False)
        self.pe_dropout = nn.Dropout(config.pe_dropout) if config.pe_dropout > 0 else nn.Identity()
        self.command_head = nn.Linear(d, NUM_CHANNELS)
        self.behavior_head = nn.Linear(d, NUM_BEHAVIOR_CLASSES)
        self.mode_head = nn.Linear(d, NUM_MODES)
        self.register_buffer("pe_past", sinusoidal_encoding(m, d), persistent=False)
        self.register_buffer("pe_future", sinusoidal_encoding(n, d), persistent=False)
        self.register_buffer("mood_mask", mood_mask_table(), persistent=False)
        # Index of the behavior query token in the sequence (the mode query follows it).
        self._query_at = (1 if config.diffusion else 0) + 1 + 2 * config.history_length
        self.register_buffer("attention_mask", heads_context_mask(config), persistent=False)

    # ------------------------------------------------------------------------------------------ pieces

    def condition_tokens(self, human: Tensor, past: Tensor, mood: Tensor,
                         drop_commands: Tensor | None = None, operator: Tensor | None = None) -> Tensor:
        """Mood, human, past-command and query tokens: ``(B, 1 + 2H + 2, d)``, H = ``config.history_length``.

        Args:
            human: ``(B, M, 8)`` normalized human poses + tracked flag.
            past: ``(B, M, 11)`` normalized past commands + mode flag.
            mood: ``(B,)`` int64 mood indices.
            drop_commands: optional ``(B,)`` bool; True replaces that sample's past-command tokens by the
                null token (classifier-free guidance). Ignored where the config never uses commands.
            operator: optional ``(B,)`` int64 rows of the operator table (0: any operator; None: all 0).
                Only for a config with ``operators``.
        """
        b = human.shape[0]
        cfg = self.config
        d, k, single = cfg.latent_dim, cfg.history_length, cfg.history_tokens == "single"
        if cfg.use_human:
            h_tok = self.human_encoder(human.reshape(b, -1))[:, None] if single else self.human_encoder(human)
        else:
            h_tok = self.null_human.expand(b, k, d)
        if not cfg.use_commands:
            p_tok = self.null_commands.expand(b, k, d)
        else:
            p_tok = self.past_encoder(past.reshape(b, -1))[:, None] if single else self.past_encoder(past)
            if drop_commands is not None:
                p_tok = torch.where(drop_commands[:, None, None], self.null_commands, p_tok)
        if not single:
            h_tok, p_tok = h_tok + self.pe_past, p_tok + self.pe_past
        mood_tok = self.mood_embedding(mood)[:, None]
        if cfg.operators:
            if operator is None:
                operator = torch.zeros_like(mood)
            mood_tok = mood_tok + self.operator_embedding(operator)[:, None]
        elif operator is not None:
            raise ValueError("operator: this network is not conditioned on operators")
        queries = torch.stack([self.behavior_query, self.mode_query]).expand(b, 2, d)
        return torch.cat([mood_tok, h_tok, p_tok, queries], dim=1)

    def step_tokens(self) -> Tensor:
        """``(T, d)`` diffusion-step tokens of every step ``t = 0 .. T-1``."""
        return self.step_mlp(self.step_pe)

    def output_tokens(self, x_t: Tensor | None, batch: int) -> Tensor:
        """``(B, N, d)``: encoded ``x_t (B, N, 10)`` (diffusion) or the learned queries (baseline)."""
        if self.config.diffusion:
            if x_t is None:
                raise ValueError("the diffusion network needs x_t")
            return self.output_encoder(x_t) + self.pe_future
        return (self.output_queries + self.pe_future).expand(batch, -1, -1)

    def run(self, cond: Tensor, out_tokens: Tensor, step_token: Tensor | None) -> tuple[Tensor, Tensor]:
        """Encode the full sequence.

        Args:
            cond: ``(B, 1 + 2H + 2, d)`` from :meth:`condition_tokens`.
            out_tokens: ``(B, N, d)`` from :meth:`output_tokens`.
            step_token: ``(B, 1, d)`` (diffusion) or None (baseline).

        Returns:
            ``x0 (B, N, 10)`` from the output tokens and the two query tokens ``(B, 2, d)``.
        """
        parts = [cond, out_tokens] if step_token is None else [step_token, cond, out_tokens]
        mask = self.attention_mask if self.attention_mask.numel() else None
        h = self.encoder(self.pe_dropout(torch.cat(parts, dim=1)), mask=mask)
        n = self.config.future_frames
        return self.command_head(h[:, -n:]), h[:, self._query_at:self._query_at + 2]

    def classify(self, query_tokens: Tensor, mood: Tensor) -> tuple[Tensor, Tensor]:
        """Behavior logits ``(B, 16)`` (masked by mood with -inf) and mode logits ``(B, 2)``."""
        behavior = self.behavior_head(query_tokens[:, 0])
        behavior = behavior.masked_fill(~self.mood_mask[mood], float("-inf"))
        return behavior, self.mode_head(query_tokens[:, 1])

    # ------------------------------------------------------------------------------------------ forward

    def forward(self, x_t: Tensor | None, t: Tensor | None, human: Tensor, past: Tensor, mood: Tensor,
                drop_commands: Tensor | None = None, operator: Tensor | None = None) -> NetworkOutput:
        """One pass (training and tests). ``x_t (B, N, 10)`` and ``t (B,)`` int64 are None for the baseline."""
        b = human.shape[0]
        cond = self.condition_tokens(human, past, mood, drop_commands, operator)
        step = None
        if self.config.diffusion:
            if t is None:
                raise ValueError("the diffusion network needs the step t")
            step = self.step_mlp(self.step_pe[t])[:, None]
        x0, queries = self.run(cond, self.output_tokens(x_t, b), step)
        behavior, mode = self.classify(queries, mood)
        return NetworkOutput(x0, behavior, mode)
