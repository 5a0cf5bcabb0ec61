"""Projection head for the contrastive embedding (MoCo v2 / SimCLR practice): MLP, then L2 norm.

Contrastive losses then act on the unit sphere (dot product = cosine similarity), and the
representation the decoder uses is spared from being forced onto it.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F


class ProjectionHead(nn.Module):
    def __init__(self, hidden_dim: int, embedding_dim: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(hidden_dim, hidden_dim), nn.ReLU(inplace=True),
                                 nn.Linear(hidden_dim, embedding_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x [B, D] -> [B, D_emb], unit length."""
        return F.normalize(self.net(x), dim=-1)
