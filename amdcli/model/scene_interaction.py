"""Scene interaction encoder, paper Eq. 4: F_cross = MHA(H_mode + pos, K_{t+n+l}, V_{t+n+l}).

The target, neighbour and lane features are merged into one token set (a learned embedding tells
the three kinds apart) and first mixed by self-attention, which gives the contextualised target
feature used as the contrastive embedding. Then K latent mode queries H_mode (learned mode vectors
plus the target's context: the "latent variable mechanism"), plus a sinusoidal positional encoding of
the mode index, cross-attend over the merged keys/values; padding tokens are masked out.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from amdcli.model.attention import check_supported, encoder_stack, multi_head_attention
from amdcli.model.layers import small_embedding

TARGET, NEIGHBOUR, LANE = 0, 1, 2


def sinusoidal_encoding(n: int, d: int) -> torch.Tensor:
    """The Transformer's fixed positional encoding, [n, d]."""
    pos = torch.arange(n, dtype=torch.float32)[:, None]                    # [n, 1]
    freq = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
    pe = torch.zeros(n, d)
    pe[:, 0::2] = torch.sin(pos * freq)
    pe[:, 1::2] = torch.cos(pos * freq)[:, : d // 2]
    return pe


class SceneInteraction(nn.Module):
    def __init__(self, hidden_dim: int, num_heads: int, num_modes: int, num_layers: int, dropout: float):
        super().__init__()
        d = hidden_dim
        self.kind_embed = small_embedding(3, d)
        layer = nn.TransformerEncoderLayer(d, num_heads, 2 * d, dropout, batch_first=True, norm_first=True)
        self.self_attention = nn.TransformerEncoder(layer, num_layers, enable_nested_tensor=False)
        check_supported(self.self_attention)
        self.h_mode = nn.Parameter(torch.randn(num_modes, d) * 0.1)            # [K, D] latent mode features
        self.register_buffer("pos", sinusoidal_encoding(num_modes, d), persistent=False)  # [K, D]
        self.query_norm = nn.LayerNorm(d)
        self.cross_attention = nn.MultiheadAttention(d, num_heads, dropout=dropout, batch_first=True)
        self.norm1 = nn.LayerNorm(d)
        self.ffn = nn.Sequential(nn.Linear(d, 2 * d), nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(2 * d, d))
        self.norm2 = nn.LayerNorm(d)

    def context(self, tokens: torch.Tensor, kinds: torch.Tensor, valid: torch.Tensor,
                target_only: bool = False) -> torch.Tensor:
        """Self-attention over the merged scene: tokens [B, S, D], kinds [B, S] long, valid [B, S] -> [B, S, D]
        ([B, 1, D], the target's row alone, with `target_only`).

        Token 0 must be the target (always valid), so no row is fully masked.
        """
        x = tokens + self.kind_embed(kinds)                                    # [B, S, D]
        return encoder_stack(self.self_attention, x, ~valid, first_only=target_only)  # [B, S | 1, D]

    def modes(self, context: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
        """Eq. 4: K mode queries attend over the scene context [B, S, D] -> F_cross [B, K, D]."""
        target = context[:, :1]                                                # [B, 1, D]
        q = self.query_norm(self.h_mode[None] + target) + self.pos             # [B, K, D] H_mode + pos
        att = multi_head_attention(self.cross_attention, q, context, ~valid)  # [B, K, D]
        x = self.norm1(q + att)                                                # [B, K, D]
        return self.norm2(x + self.ffn(x))                                     # [B, K, D]
