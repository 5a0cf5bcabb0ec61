"""Mode scorer: the mode logits from each decoded trajectory read against the scene (TNT / QCNet style).

The decoder's own logit head sees only the mode feature F_cross, which holds too little of where the mode
goes for ranking (MODELLING.md: a probe on F_cross plus the decoded path picks the best mode no better than
the head). Here each mode's decoded path (detached: scoring must not bend the paths) is embedded, added to
F_cross, and the K modes attend to one another (which alternatives compete) and then once more to the
scene's tokens (agents and lanes: does this path follow a lane, cross a neighbour?) before a logit per mode.
"""

from __future__ import annotations

import torch
from torch import nn

from amdcli.model.attention import multi_head_attention
from amdcli.model.layers import MLP, TRACK_FEATURES, track_features


class ModeScorer(nn.Module):
    def __init__(self, hidden_dim: int, num_heads: int, future_steps: int):
        super().__init__()
        d = hidden_dim
        self.path_embed = MLP(future_steps * TRACK_FEATURES, d, d)
        self.query_norm = nn.LayerNorm(d)
        self.mode_attention = nn.MultiheadAttention(d, num_heads, batch_first=True)
        self.norm1 = nn.LayerNorm(d)
        self.scene_attention = nn.MultiheadAttention(d, num_heads, batch_first=True)
        self.norm2 = nn.LayerNorm(d)
        self.ffn = nn.Sequential(nn.Linear(d, 2 * d), nn.ReLU(inplace=True), nn.Linear(2 * d, d))
        self.norm3 = nn.LayerNorm(d)
        self.logit_head = MLP(d, d, 1)

    def forward(self, f_cross: torch.Tensor, loc: torch.Tensor, context: torch.Tensor,
                valid: torch.Tensor) -> torch.Tensor:
        """f_cross [B, K, D], loc [B, K, T_f, 2] (target frame), context [B, S, D], valid [B, S] -> [B, K] logits."""
        b, k, t, _ = loc.shape
        path = loc.detach()
        feats = track_features(path, torch.ones(b, k, t, dtype=torch.bool, device=loc.device))  # [B, K, T_f, 5]
        x = self.query_norm(f_cross + self.path_embed(feats.flatten(2)))       # [B, K, D]
        no_padding = torch.zeros(b, k, dtype=torch.bool, device=loc.device)     # [B, K]
        x = self.norm1(x + multi_head_attention(self.mode_attention, x, None, no_padding))      # [B, K, D]
        x = self.norm2(x + multi_head_attention(self.scene_attention, x, context, ~valid))     # [B, K, D]
        x = self.norm3(x + self.ffn(x))                                        # [B, K, D]
        return self.logit_head(x).squeeze(-1)                                  # [B, K]
