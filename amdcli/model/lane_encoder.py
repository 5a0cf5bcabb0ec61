"""Lane encoder, paper Eq. 3: F_lane = phi_A(phi_G(phi_M(l_node)), A).

Each lane polyline (VectorNet-style vectors) is embedded node by node (phi_M), summarised by a GRU
over its nodes (phi_G), then refined by a graph attention layer (phi_A) over the lane adjacency A
(plus self-loops). A data set without a map (ETH/UCY: lane_mask all False) gives all-zero lane
features, which the scene interaction masks out; the layers still run so every parameter is used
the same way in every batch (DistributedDataParallel needs that).
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from amdcli.data.schema import LANE_TYPES
from amdcli.model.layers import MLP, TRACK_FEATURES, gru_last, small_embedding, track_features


class GraphAttention(nn.Module):
    """Multi-head graph attention (GAT) over a dense adjacency: phi_A."""

    def __init__(self, hidden_dim: int, num_heads: int):
        super().__init__()
        self.h, self.dh = num_heads, hidden_dim // num_heads
        self.proj = nn.Linear(hidden_dim, hidden_dim, bias=False)
        self.att_src = nn.Parameter(torch.randn(num_heads, self.dh) * 0.1)   # [H, D/H]
        self.att_dst = nn.Parameter(torch.randn(num_heads, self.dh) * 0.1)   # [H, D/H]
        self.out = nn.Linear(hidden_dim, hidden_dim)
        self.norm = nn.LayerNorm(hidden_dim)

    def forward(self, x: torch.Tensor, adj: torch.Tensor, node_mask: torch.Tensor) -> torch.Tensor:
        """x [B, L, D], adj [B, L, L] bool (i attends to j where True), node_mask [B, L] -> [B, L, D]."""
        b, n, d = x.shape
        wh = self.proj(x).view(b, n, self.h, self.dh)                          # [B, L, H, D/H]
        src = (wh * self.att_src).sum(-1)                                      # [B, L, H]
        dst = (wh * self.att_dst).sum(-1)                                      # [B, L, H]
        logits = F.leaky_relu(src[:, :, None] + dst[:, None], 0.2)             # [B, L(i), L(j), H]
        eye = torch.eye(n, dtype=torch.bool, device=x.device)
        allowed = ((adj & node_mask[:, None, :]) | eye)[..., None]             # [B, L, L, 1]
        att = torch.softmax(logits.masked_fill(~allowed, float("-inf")), dim=2)  # [B, L, L, H]
        agg = torch.einsum("bijh,bjhd->bihd", att, wh).reshape(b, n, d)       # [B, L, D]
        return self.norm(x + self.out(F.elu(agg)))


class LaneEncoder(nn.Module):
    def __init__(self, hidden_dim: int, num_heads: int):
        super().__init__()
        d = hidden_dim
        self.phi_m = MLP(TRACK_FEATURES, d, d)
        self.phi_g = nn.GRU(d, d, batch_first=True)
        self.type_embed = small_embedding(len(LANE_TYPES), d)
        self.phi_a = GraphAttention(d, num_heads)

    def forward(self, nodes: torch.Tensor, node_mask: torch.Tensor, lane_mask: torch.Tensor,
                adj: torch.Tensor, lane_type: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """nodes [B, L, P, 2], node_mask [B, L, P], lane_mask [B, L], adj [B, L, L], lane_type [B, L]
        -> (F_lane [B, L, D], valid [B, L]); invalid lanes hold zeros."""
        b, n_l, p, _ = nodes.shape
        valid = lane_mask & node_mask.any(-1)                                  # [B, L]
        e = self.phi_m(track_features(nodes, node_mask))                       # [B, L, P, D]
        last = gru_last(self.phi_g, e.reshape(b * n_l, p, -1))                 # [B*L, D]
        f = last.view(b, n_l, -1) + self.type_embed(lane_type)                 # [B, L, D]
        f = self.phi_a(f, adj, valid)                                          # [B, L, D]
        return f * valid[..., None], valid
