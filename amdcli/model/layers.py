"""Small building blocks shared by the encoders: the MLP (phi_M) and the per-step track features."""

from __future__ import annotations

import torch
from torch import nn

TRACK_FEATURES = 5  # x, y, dx, dy, valid


class MLP(nn.Module):
    """Two linear layers with LayerNorm and ReLU between: the embedding function phi_M."""

    def __init__(self, in_dim: int, hidden_dim: int, out_dim: int):
        super().__init__()
        self.net = nn.Sequential(nn.Linear(in_dim, hidden_dim), nn.LayerNorm(hidden_dim), nn.ReLU(inplace=True),
                                 nn.Linear(hidden_dim, out_dim))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x)


def track_features(xy: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Per-step input features of a polyline: position, step displacement, validity.

    xy [..., T, 2], mask [..., T] bool -> [..., T, 5]. Masked steps give all-zero features, and the
    displacement into a step is zero unless both it and the step before are valid, so the values held
    at masked steps can never reach the network.
    """
    m = mask.unsqueeze(-1)                                              # [..., T, 1]
    xy = torch.where(m, xy, torch.zeros_like(xy))                       # [..., T, 2]
    both = m[..., 1:, :] & m[..., :-1, :]                               # [..., T-1, 1]
    step = torch.where(both, xy[..., 1:, :] - xy[..., :-1, :], torch.zeros_like(xy[..., 1:, :]))
    disp = torch.cat([torch.zeros_like(xy[..., :1, :]), step], dim=-2)  # [..., T, 2]
    return torch.cat([xy, disp, m.to(xy.dtype)], dim=-1)               # [..., T, 5]


def attention_padding(valid: torch.Tensor) -> torch.Tensor:
    """Key padding mask (True = ignore) that never masks a whole row (softmax over nothing is NaN).

    valid [M, S] bool -> [M, S]; rows without any valid entry are left fully unmasked, and their
    outputs must be discarded by the caller (they are: such agents/lanes are masked downstream).
    """
    empty = ~valid.any(dim=-1, keepdim=True)                            # [M, 1]
    return ~valid & ~empty
