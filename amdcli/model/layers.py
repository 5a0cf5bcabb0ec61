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
    """Per-step input features of a polyline: position, displacement per step, validity.

    xy [..., T, 2], mask [..., T] bool -> [..., T, 5]. The displacement at a valid step is taken from
    the previous *valid* step and divided by the number of steps between them (a velocity in metres
    per step), so a track with dropped points (sensor gaps, TA's Mask/Simplify) keeps its motion
    information; it is zero at a track's first valid step. Masked steps give all-zero features: the
    values held at masked steps can never reach the network.
    """
    t = mask.shape[-1]
    m = mask.unsqueeze(-1)                                              # [..., T, 1]
    xy = torch.where(m, xy, torch.zeros_like(xy))                       # [..., T, 2]
    steps = torch.arange(t, device=mask.device).expand(mask.shape)      # [..., T]
    last_valid = torch.cummax(torch.where(mask, steps, -1), dim=-1).values          # [..., T] at or before t
    prev = torch.cat([torch.full_like(last_valid[..., :1], -1), last_valid[..., :-1]], dim=-1)  # before t
    has_prev = mask & (prev >= 0)                                       # [..., T]
    prev_xy = xy.gather(-2, prev.clamp(min=0).unsqueeze(-1).expand(xy.shape))        # [..., T, 2]
    gap = (steps - prev).clamp(min=1).unsqueeze(-1).to(xy.dtype)        # [..., T, 1]
    disp = torch.where(has_prev.unsqueeze(-1), (xy - prev_xy) / gap, torch.zeros_like(xy))  # [..., T, 2]
    return torch.cat([xy, disp, m.to(xy.dtype)], dim=-1)               # [..., T, 5]


def attention_padding(valid: torch.Tensor) -> torch.Tensor:
    """Key padding mask (True = ignore) that never masks a whole row (softmax over nothing is NaN).

    valid [M, S] bool -> [M, S]; rows without any valid entry are left fully unmasked, and their
    outputs must be discarded by the caller (they are: such agents/lanes are masked downstream).
    """
    empty = ~valid.any(dim=-1, keepdim=True)                            # [M, 1]
    return ~valid & ~empty


def small_embedding(num: int, dim: int) -> nn.Embedding:
    """A lookup embedding initialised at std 0.02 (BERT practice): PyTorch's N(0, 1) default would give
    every pedestrian the same feature of norm ~sqrt(D), drowning the input-dependent part at start."""
    emb = nn.Embedding(num, dim)
    nn.init.normal_(emb.weight, std=0.02)
    return emb


def needs_torch_gru(gru: nn.GRU) -> bool:
    """Whether `gru` must run as torch's GRU: under autograd (training keeps torch's) or in a form gru_steps
    does not cover."""
    return torch.is_grad_enabled() or gru.num_layers != 1 or gru.bidirectional or not gru.batch_first


def gru_steps(gru: nn.GRU, gates_in: torch.Tensor, h: torch.Tensor, every_step: bool = False) -> torch.Tensor:
    """A one-layer GRU run step by step from its input gates gates_in [N or 1, T, 3H] (the input projection,
    shared by every row where its first dimension is 1) and h [N, H] -> the last hidden state [N, H], or every
    step's [N, T, H]. The same operations as torch's GRU, gate order r, z, n; one small matmul per step."""
    outs = []
    for step in range(gates_in.shape[1]):   # T <= 12 steps, each over the whole batch: not a loop over rows
        gh = torch.nn.functional.linear(h, gru.weight_hh_l0, gru.bias_hh_l0)   # [N, 3H]
        i_r, i_z, i_n = gates_in[:, step].chunk(3, 1)
        h_r, h_z, h_n = gh.chunk(3, 1)
        r, z = torch.sigmoid(i_r + h_r), torch.sigmoid(i_z + h_z)
        new = torch.tanh(i_n + r * h_n)                                        # [N, H]
        h = new + z * (h - new)
        outs.append(h)
    return torch.stack(outs, 1) if every_step else h


def gru_last(gru: nn.GRU, x: torch.Tensor) -> torch.Tensor:
    """The last hidden state of a one-layer batch-first `gru` over x [N, T, D] from zeros -> [N, H].

    Without autograd it runs step by step (gru_steps): the input gates of all steps in one matmul, then one
    small matmul per step, about 1.4x faster than torch's fused GRU on 1-2 CPU threads for the short sequences
    of this model, with the same numbers."""
    if needs_torch_gru(gru):
        return gru(x)[1][0]
    gates_in = torch.nn.functional.linear(x, gru.weight_ih_l0, gru.bias_ih_l0)   # [N, T, 3H]
    return gru_steps(gru, gates_in, x.new_zeros(x.shape[0], gru.hidden_size))
