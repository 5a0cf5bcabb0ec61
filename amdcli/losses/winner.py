"""Winner-takes-all: the mode closest to the ground truth, the one the regression terms train."""

from __future__ import annotations

import torch


def winner_mode(loc: torch.Tensor, gt: torch.Tensor, mask: torch.Tensor, metric: str = "ade") -> torch.Tensor:
    """loc [B, K, T_f, 2], gt [B, T_f, 2], mask [B, T_f] bool -> [B] long index of the best mode.

    metric "ade": mean L2 error over the valid steps; "fde": L2 error at the last valid step.
    A sample without any valid future step gets mode 0 (the losses give it zero weight).
    """
    err = torch.linalg.vector_norm(loc - gt[:, None], dim=-1)               # [B, K, T_f]
    m = mask[:, None].to(err.dtype)                                         # [B, 1, T_f]
    if metric == "ade":
        score = (err * m).sum(-1) / m.sum(-1).clamp(min=1.0)                # [B, K]
    elif metric == "fde":
        t = mask.shape[1]
        last = (t - 1 - torch.flip(mask, dims=[1]).to(torch.int64).argmax(dim=1))  # [B] last valid step
        score = err.gather(2, last[:, None, None].expand(-1, err.shape[1], 1))[..., 0]  # [B, K]
    else:
        raise ValueError(f"winner metric must be 'ade' or 'fde', got {metric!r}")
    return score.argmin(dim=1)
