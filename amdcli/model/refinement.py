"""Propose-then-refine (QCNet's second stage), optional: `model.refine = true`.

The decoder's K paths are proposals. Each proposal (detached: the refinement does not move the
proposal it corrects), embedded as a whole path, joins its mode feature F_cross; that query attends
over the scene context once more (the lanes and agents the path passes), and a head adds a per-step
offset to the proposal and gives the refined Laplace scales. The mode logits are taken from the
refined feature, so the ranking sees each path's geometry against the map, which F_cross alone does
not hold (docs/model.md). The offset head starts at zero: at initialisation the refined paths are the
proposals.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from amdcli.model.attention import multi_head_attention
from amdcli.model.layers import MLP


class ModeRefinement(nn.Module):
    def __init__(self, hidden_dim: int, num_heads: int, future_steps: int, min_scale: float, dropout: float):
        super().__init__()
        d = hidden_dim
        self.min_scale = min_scale
        self.path_embed = MLP(2 * future_steps, d, d)
        self.query_norm = nn.LayerNorm(d)
        self.cross_attention = nn.MultiheadAttention(d, num_heads, dropout=dropout, batch_first=True)
        self.norm1 = nn.LayerNorm(d)
        self.ffn = nn.Sequential(nn.Linear(d, 2 * d), nn.ReLU(inplace=True), nn.Dropout(dropout), nn.Linear(2 * d, d))
        self.norm2 = nn.LayerNorm(d)
        self.head = MLP(d, d, 4 * future_steps)                              # per step: offset (2), scale (2)
        nn.init.zeros_(self.head.net[-1].weight)
        nn.init.zeros_(self.head.net[-1].bias)

    def forward(self, f_cross: torch.Tensor, proposal: torch.Tensor, context: torch.Tensor,
                valid: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """f_cross [B, K, D], proposal [B, K, T_f, 2], context [B, S, D], valid [B, S]
        -> loc [B, K, T_f, 2], scale [B, K, T_f, 2] (> 0), refined feature [B, K, D]."""
        b, k, t, _ = proposal.shape
        base = proposal.detach()
        q = self.query_norm(f_cross + self.path_embed(base.reshape(b, k, 2 * t)))  # [B, K, D]
        att = multi_head_attention(self.cross_attention, q, context, ~valid)       # [B, K, D]
        x = self.norm1(q + att)                                                    # [B, K, D]
        x = self.norm2(x + self.ffn(x))                                            # [B, K, D]
        offset, raw_scale = self.head(x).view(b, k, t, 4).split(2, dim=-1)         # [B, K, T_f, 2] each
        return base + offset, F.softplus(raw_scale) + self.min_scale, x
