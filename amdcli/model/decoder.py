"""Multi-modal decoder: a single-layer GRU per mode and a Laplace MDN head (paper "Multi-modal Decoder").

All B x K modes run as one batch through one GRU (shared weights, no loop over modes): the mode's
F_cross feature is the initial hidden state, and the input at future step t is a learned step
embedding (small: STEP_INPUT values), which tells the GRU where it is. HiVT feeds the mode feature
itself at every step; with B x K sequences that input projection was ~40 % of the decoder's CPU time
and the mode information is already in the hidden state. Per step the head gives the Laplace location (as a displacement, summed over steps so
the track starts at the target's current position, the frame origin) and scale (softplus + floor);
per mode a logit gives its probability.
"""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from amdcli.model.layers import MLP, needs_torch_gru, gru_steps

STEP_INPUT = 16


class MultiModalDecoder(nn.Module):
    def __init__(self, hidden_dim: int, future_steps: int, min_scale: float):
        super().__init__()
        d = hidden_dim
        self.future_steps = future_steps
        self.min_scale = min_scale
        self.step_embed = nn.Parameter(torch.randn(future_steps, STEP_INPUT))  # [T_f, STEP_INPUT]
        self.gru = nn.GRU(STEP_INPUT, d, batch_first=True)
        self.laplace_head = nn.Linear(d, 4)                                   # per step: loc (2), scale (2)
        self.logit_head = MLP(d, d, 1)

    def paths(self, f_cross: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """F_cross [B, K, D] -> loc [B, K, T_f, 2], scale [B, K, T_f, 2] (> 0)."""
        b, k, d = f_cross.shape
        if needs_torch_gru(self.gru):
            h0 = f_cross.reshape(1, b * k, d)                                  # [1, B*K, D]
            x = self.step_embed.expand(b * k, -1, -1)                          # [B*K, T_f, STEP_INPUT]
            out, _ = self.gru(x, h0.contiguous())                              # [B*K, T_f, D]
        else:    # every sequence has the same inputs: their gates once, not B*K times
            gates_in = F.linear(self.step_embed, self.gru.weight_ih_l0, self.gru.bias_ih_l0)[None]  # [1, T_f, 3D]
            out = gru_steps(self.gru, gates_in, f_cross.reshape(b * k, d), every_step=True)        # [B*K, T_f, D]
        out = out.view(b, k, self.future_steps, d)                             # [B, K, T_f, D]
        step, raw_scale = self.laplace_head(out).split(2, dim=-1)              # [B, K, T_f, 2] each
        return torch.cumsum(step, dim=2), F.softplus(raw_scale) + self.min_scale

    def winner_paths(self, f_cross: torch.Tensor, pick_winner) -> tuple[torch.Tensor, torch.Tensor]:
        """`paths`, with gradient through the winning modes' paths alone: every mode decoded without autograd,
        `pick_winner(loc [B, K, T_f, 2]) -> [B]` (or [B, W] for several winners, e.g. nested winner-takes-all)
        chooses the modes per sample, and those are decoded again with autograd into their rows, each distinct
        mode once. Winner-takes-all losses train only those rows, so the gradients are those of `paths` (the
        other rows' are zero) at about W/K of the backward cost; the values are the same."""
        with torch.no_grad():
            loc, scale = self.paths(f_cross)                                   # [B, K, T_f, 2] each
        winner = pick_winner(loc)                                              # [B] or [B, W]
        winner = winner[:, None] if winner.dim() == 1 else winner              # [B, W]
        b = torch.arange(f_cross.shape[0], device=f_cross.device)
        loc_w, scale_w = self.paths(f_cross[b[:, None], winner])               # [B, W, T_f, 2] each
        for w in range(winner.shape[1]):
            new = (winner[:, :w] != winner[:, w:w + 1]).all(1)                  # [B] not written yet
            rows, cols = b[new], winner[new, w]
            loc = loc.index_put((rows, cols), loc_w[new, w])
            scale = scale.index_put((rows, cols), scale_w[new, w])
        return loc, scale

    def logits(self, f_cross: torch.Tensor) -> torch.Tensor:
        """F_cross [B, K, D] -> [B, K] mode logits."""
        return self.logit_head(f_cross).squeeze(-1)

    def forward(self, f_cross: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """F_cross [B, K, D] -> loc [B, K, T_f, 2], scale [B, K, T_f, 2] (> 0), logits [B, K]."""
        return (*self.paths(f_cross), self.logits(f_cross))
